"""The sweep runner: units in, rows streamed to a JSON-lines file, resumable.

Streaming: each finished row is one ``os.write`` of one complete line on a file
opened ``O_APPEND`` (then fsync'd), so an interrupted sweep -- Ctrl-C, a killed
driver, a lost node -- keeps every row it reported and at worst one torn last
line, which :func:`read_rows` drops (and ``--resume`` cuts off before
appending). ``--resume`` skips units whose ``key`` is already in the file
(failed ones too, unless ``retry_failed``): finished work is never recomputed.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

from hybrid.errors import InputError
from hybrid.io import _default, check_writable
from hybrid.scale.instances import InstanceSpec
from hybrid.scale.units import PlanUnit


@dataclass
class SweepConfig:
    """Instances x strategies x seeds, with per-strategy options."""

    instances: list[InstanceSpec]
    strategies: list[str]
    seeds: list[int]
    options: dict[str, tuple[str, ...]] = field(default_factory=dict)  # strategy -> k=v
    common_options: tuple[str, ...] = ()
    levels: str = "end"
    time_limit: float | None = None
    top_k: int = 5
    objective: str | None = None


def build_units(cfg: SweepConfig) -> list[PlanUnit]:
    """All units, instance-major (so a partial sweep covers whole instances first)."""
    if not cfg.strategies:
        raise InputError("no strategies given", field="--strategies")
    if not cfg.seeds:
        raise InputError("no seeds given", field="--seeds")
    units = []
    for inst in cfg.instances:
        for strat in cfg.strategies:
            opts = tuple(cfg.common_options) + tuple(cfg.options.get(strat, ()))
            for seed in cfg.seeds:
                units.append(PlanUnit(instance=inst, strategy=strat, options=opts, seed=seed,
                                      levels=cfg.levels, time_limit=cfg.time_limit,
                                      top_k=cfg.top_k, objective=cfg.objective))
    return units


def read_rows(path: str | Path) -> tuple[list[dict[str, Any]], int]:
    """Rows of a JSON-lines file and the byte length of its complete lines
    (a torn last line -- no newline, or not JSON -- is not counted)."""
    p = Path(path)
    if not p.exists():
        return [], 0
    data = p.read_bytes()
    rows, good = [], 0
    pos = 0
    while pos < len(data):
        nl = data.find(b"\n", pos)
        if nl < 0:
            break  # torn last line
        line = data[pos:nl].strip()
        if line:
            try:
                row = json.loads(line)
            except ValueError:
                row = None
            if isinstance(row, dict) and "key" in row:
                rows.append(row)
        pos = nl + 1
        good = pos
    return rows, good


class RowSink:
    """Append-only JSON-lines writer: one write + fsync per row."""

    def __init__(self, path: str | Path, truncate_to: int | None = None) -> None:
        self.path = Path(path)
        self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        if truncate_to is not None and os.fstat(self.fd).st_size > truncate_to:
            os.ftruncate(self.fd, truncate_to)  # drop a torn last line before appending

    def write(self, row: dict[str, Any]) -> None:
        line = json.dumps(row, default=_default, separators=(",", ":")) + "\n"
        os.write(self.fd, line.encode("utf-8"))
        os.fsync(self.fd)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class SweepResult:
    rows: list[dict[str, Any]]  # this sweep's rows: kept ones from the file, then new ones
    computed: int
    skipped: int
    failed: int
    wall_s: float
    executor: str = ""
    workers: int = 0
    startup_s: float = 0.0

    @property
    def per_minute(self) -> float:
        return 60.0 * self.computed / self.wall_s if self.wall_s > 0 else 0.0


def run_sweep(units: Iterable[Any], executor: Any, out: str | Path, *, resume: bool = False,
              overwrite: bool = False, retry_failed: bool = False,
              on_row: Callable[[dict[str, Any]], None] | None = None,
              on_start: Callable[[int, int], None] | None = None) -> SweepResult:
    """Run the units not yet in ``out`` on ``executor``; stream their rows to ``out``.

    ``on_start(total, skipped)`` is called once, ``on_row(row)`` per finished row
    (progress displays; it may raise ``KeyboardInterrupt`` to stop). Rows already
    written stay written whatever happens.
    """
    out = check_writable(out, "--out")
    with _exclusive(out):
        return _run_locked(units, executor, out, resume, overwrite, retry_failed, on_row, on_start)


class _exclusive:
    """An exclusive lock on the rows file for the whole sweep (``flock``: released
    by the kernel when the process ends, however it ends). Two sweeps on one
    ``--out`` (or a ``--resume`` beside a running sweep) used to both run every
    unit and write duplicate rows; the second is now refused at once. A file this
    lock created and nothing wrote to is removed again."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fd = -1
        self.created = False

    def __enter__(self) -> Self:
        import fcntl

        self.created = not self.path.exists()
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            self.fd = -1
            raise InputError("another sweep is writing this file (it holds its lock); wait for "
                             "it to finish, or give another --out", file=self.path,
                             field="--out") from None
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.created and os.fstat(self.fd).st_size == 0:
                self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)  # (releases the lock)
            self.fd = -1


def _run_locked(units: Iterable[Any], executor: Any, out: Path, resume: bool, overwrite: bool,
                retry_failed: bool, on_row: Callable[[dict[str, Any]], None] | None,
                on_start: Callable[[int, int], None] | None) -> SweepResult:
    units = _dedupe(units)
    keys = {u.key for u in units}
    old_rows, good = read_rows(out)
    if old_rows and not (resume or overwrite):
        raise InputError(f"{out} already holds {len(old_rows)} rows: pass --resume to continue "
                         "that sweep or --overwrite to start again", file=out, field="--out")
    if overwrite and not resume:
        old_rows, good = [], 0
        out.write_text("")
    done: dict[str, dict[str, Any]] = {}
    for r in old_rows:
        if r["key"] in keys and not (retry_failed and r.get("status") != "ok"):
            done[r["key"]] = r
    todo = [u for u in units if u.key not in done]
    if on_start is not None:
        on_start(len(units), len(done))
    new: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    startup = 0.0
    if todo:
        if hasattr(executor, "start"):
            executor.start()
            startup = float(getattr(executor, "startup_s", 0.0))
            t0 = time.perf_counter()
        with RowSink(out, truncate_to=good) as sink:
            for row in _rows(executor, todo):
                sink.write(row)
                new.append(row)
                if on_row is not None:
                    on_row(row)
    wall = time.perf_counter() - t0
    return SweepResult(rows=list(done.values()) + new, computed=len(new), skipped=len(done),
                       failed=sum(r.get("status") != "ok" for r in new), wall_s=wall,
                       executor=getattr(executor, "name", ""),
                       workers=int(getattr(executor, "workers", 0)), startup_s=startup)


def _rows(executor: Any, units: list[Any]) -> Iterator[dict[str, Any]]:
    yield from executor.map_unordered(units)


def _dedupe(units: Iterable[Any]) -> list[Any]:
    seen: set[str] = set()
    out = []
    for u in units:
        if u.key not in seen:
            seen.add(u.key)
            out.append(u)
    return out
