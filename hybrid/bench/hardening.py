"""`hybrid bench hardening`: every case of issue 19 ("Hardening") run end to end from the CLI.

Each case builds its hostile or careless input in a fresh temporary directory
(a 1e300 scene, a YAML alias bomb, 100k nested ``[``, a 1.6M-object problem,
outputs that name inputs, kills and signals at chosen stages, two sweeps on one
``--out``, a local Ray's sockets, every tampered report the issue lists, ...),
runs ``python -m hybrid ...`` on it as a separate process under a wall-clock
limit (and a memory limit where the issue's failure was memory), and compares
what it observes -- exit code, the first line of the message, wall time, peak
RSS -- with the outcome the issue's "What to build" asks for. The table is the
issue's closing note: one row per case, ``ok`` when the outcome is the
documented one. ``--only WORD`` runs the cases whose id contains WORD.

Why a benchmark and not a test: it runs the real command lines (a process per
case, the signals and kills from outside, as a user or a scheduler would) and
takes a few minutes; the unit tests of each item stay in the suite (the ``test``
column names the one covering each case). Linux only (it reads ``/proc`` for a
process tree and its sockets).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

DESCRIPTION = "issue 19's hostile inputs, signals and tampered reports, each run from the CLI"
COLUMNS = ["group", "case", "expected", "observed", "ok", "test"]

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Proc:
    """One finished (or killed) child: what a user's shell would see of it."""

    argv: list[str]
    rc: int | None
    stdout: str
    stderr: str
    wall_s: float
    peak_rss_mb: float
    timed_out: bool = False
    cwd: str = ""

    def first_line(self, width: int = 200) -> str:
        """The message a user reads first: stderr's first line, else stdout's (the
        case's scratch directory written ``.``)."""
        for text in (self.stderr, self.stdout):
            for line in text.splitlines():
                if line.strip():
                    s = line.strip().replace(self.cwd + "/", "./")
                    return s if len(s) <= width else s[: width - 3] + "..."
        return "(no output)"

    @property
    def traceback(self) -> bool:
        return "Traceback (most recent call last)" in self.stderr

    def brief(self, rss: bool = False) -> str:
        """``exit N, 1.2 s[, 80 MB]: first line``."""
        code = "timed out" if self.timed_out else f"exit {self.rc}"
        extra = f", {self.peak_rss_mb:.0f} MB" if rss else ""
        tb = " (TRACEBACK)" if self.traceback else ""
        return f"{code}, {self.wall_s:.1f} s{extra}{tb}: {self.first_line()}"


@dataclass
class Child:
    """A started child: its process, where its output goes, when it started."""

    popen: subprocess.Popen
    out: IO[str]
    err: IO[str]
    t0: float

    @property
    def pid(self) -> int:
        return self.popen.pid


@dataclass
class Ctx:
    """What a case needs: its scratch directory, the checkout, and a way to run the CLI."""

    tmp: Path
    timeout_scale: float = 1.0
    env: dict[str, str] = field(default_factory=dict)

    def path(self, name: str) -> Path:
        return self.tmp / name

    def write(self, name: str, text: str | bytes) -> Path:
        p = self.tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text)
        return p

    def argv(self, *args: str | Path) -> list[str]:
        return [sys.executable, "-m", "hybrid", *map(str, args)]

    def start(self, argv: Sequence[str | Path], mem_gib: float | None = None,
              fsize: int | None = None) -> Child:
        """A child in its own session (so a kill can reach its whole tree), output to
        files; ``mem_gib`` caps its address space, ``fsize`` the size of any file it
        writes (a full disk, seen by one process: its writes fail with EFBIG)."""
        out = tempfile.TemporaryFile("w+", dir=self.tmp)  # noqa: SIM115 (closed in finish)
        err = tempfile.TemporaryFile("w+", dir=self.tmp)  # noqa: SIM115
        limit = None if mem_gib is None else int(mem_gib * 2**30)

        def child() -> None:
            import resource

            if limit is not None:
                resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            if fsize is not None:
                resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

        t0 = time.perf_counter()
        popen = subprocess.Popen([str(a) for a in argv], stdout=out, stderr=err, cwd=self.tmp,
                                 env=self.env, start_new_session=True,
                                 preexec_fn=child)  # noqa: PLW1509 (setrlimit needs it; no threads here)
        return Child(popen, out, err, t0)

    def finish(self, child: Child, timeout: float) -> Proc:
        """Wait (``wait4``: the child's own peak RSS) for at most ``timeout`` s from its
        start, then SIGKILL its session."""
        deadline = child.t0 + timeout * self.timeout_scale
        timed_out = False
        while True:
            pid, status, ru = os.wait4(child.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                timed_out = True
                kill_tree(child.pid)
                _, status, ru = os.wait4(child.pid, 0)
                break
            time.sleep(0.02)
        wall = time.perf_counter() - child.t0
        rc = os.waitstatus_to_exitcode(status)
        child.popen.returncode = rc  # (reaped here: Popen must not wait for it again)
        texts = []
        for f in (child.out, child.err):
            f.seek(0)
            texts.append(f.read())
            f.close()
        argv = [str(a) for a in child.popen.args]  # type: ignore[union-attr]
        return Proc(argv, rc, texts[0], texts[1], wall, ru.ru_maxrss / 1024.0, timed_out, str(self.tmp))

    def run(self, argv: Sequence[str | Path], timeout: float = 60.0, mem_gib: float | None = None,
            fsize: int | None = None) -> Proc:
        return self.finish(self.start(argv, mem_gib, fsize), timeout)

    def hybrid(self, *args: str | Path, timeout: float = 60.0, mem_gib: float | None = None,
               fsize: int | None = None) -> Proc:
        return self.run(self.argv(*args), timeout, mem_gib, fsize)


def running(proc: Child) -> bool:
    """Whether the child has not exited, without reaping it (``finish`` reads its
    resource use from ``wait4``; ``Popen.poll`` would take that away)."""
    try:
        return os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None
    except ChildProcessError:
        return False


def descendants(pid: int) -> list[int]:
    """Every live process below ``pid`` (from ``/proc/*/stat``'s parent ids)."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", encoding="ascii", errors="replace") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def alive(pids: Sequence[int]) -> list[int]:
    """Those of ``pids`` still running (a zombie is dead)."""
    out = []
    for p in pids:
        try:
            with open(f"/proc/{p}/stat", encoding="ascii", errors="replace") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state not in ("Z", "X"):
            out.append(p)
    return out


def wait_gone(pids: Sequence[int], limit: float) -> list[int]:
    t0 = time.monotonic()
    left = alive(pids)
    while left and time.monotonic() - t0 < limit:
        time.sleep(0.2)
        left = alive(left)
    return left


def kill_tree(pid: int) -> None:
    """SIGKILL ``pid``'s session and whatever of its tree left it (cleanup only)."""
    kids = descendants(pid)
    try:
        os.killpg(pid, signal.SIGKILL)
    except OSError:
        pass
    for k in kids:
        try:
            os.kill(k, signal.SIGKILL)
        except OSError:
            pass


@dataclass
class Case:
    id: str
    group: str
    expected: str
    fn: Callable[[Ctx], tuple[str, bool]]
    test: str = ""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--only", action="append", default=[], metavar="WORD",
                   help="run only the cases whose id contains WORD (repeatable)")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--timeout-scale", type=float, default=1.0, metavar="F",
                   help="multiply every case's wall-clock limit (a slow or busy machine)")
    p.add_argument("--keep", metavar="DIR", help="build the cases in DIR and keep it (default: a "
                                                 "temporary directory, removed)")
    p.add_argument("--markdown", action="store_true",
                   help="print the table as Markdown (for the issue's closing note) instead")


def _cases(only: list[str]) -> list[Case]:
    from hybrid.bench._hardening_cases import CASES

    return [c for c in CASES if not only or any(w in c.id for w in only)]


def run(args: argparse.Namespace) -> list[dict]:
    from hybrid.errors import InputError

    if not sys.platform.startswith("linux"):
        raise InputError("hybrid bench hardening reads /proc: Linux only", field="bench hardening")
    if not args.timeout_scale > 0:
        raise InputError(f"--timeout-scale must be > 0, got {args.timeout_scale}", field="--timeout-scale")
    cases = _cases(args.only)
    if not cases:
        raise InputError(f"no case id contains {' or '.join(args.only)}", field="--only")
    if args.list:
        return [{"group": c.group, "case": c.id, "expected": c.expected, "test": c.test} for c in cases]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    rows = []
    with tempfile.TemporaryDirectory(prefix="hybrid-hardening-") as scratch:
        base = Path(args.keep) if args.keep else Path(scratch)
        for c in cases:
            tmp = base / c.id
            tmp.mkdir(parents=True, exist_ok=True)
            ctx = Ctx(tmp, args.timeout_scale, env)
            t0 = time.perf_counter()
            try:
                observed, ok = c.fn(ctx)
            except Exception as exc:  # noqa: BLE001 (a case that breaks is a failed row, not a lost table)
                observed, ok = f"checker error: {type(exc).__name__}: {exc}", False
            row = {"group": c.group, "case": c.id, "expected": c.expected, "observed": observed,
                   "ok": ok, "test": c.test, "case_s": time.perf_counter() - t0}
            rows.append(row)
            print(f"[{'ok' if ok else 'NO'}] {c.id} ({row['case_s']:.1f} s): {observed}",
                  file=sys.stderr, flush=True)
    return rows


def _cell(v: object) -> str:
    s = ("yes" if v else "NO") if isinstance(v, bool) else ("-" if v is None else str(v))
    return s.replace("|", "\\|").replace("\n", " ")


def format_rows(rows: list[dict], args: argparse.Namespace) -> str:
    """Markdown (``--markdown``: the issue's closing note), else one block per case:
    sentences do not fit right-aligned columns."""
    cols = ["group", "case", "expected", "test"] if getattr(args, "list", False) else COLUMNS
    if getattr(args, "markdown", False):
        lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_cell(r.get(c)) for c in cols) + " |" for r in rows]
        return "\n".join(lines)
    out = []
    for r in rows:
        head = f"[{_cell(r.get('ok')) if 'ok' in r else '--'}] {r['case']} ({r['group']})"
        out += [head] + [f"    {c}: {_cell(r.get(c))}" for c in cols if c not in ("group", "case", "ok")]
    done = [r for r in rows if "ok" in r]
    if done:
        out.append(f"{sum(bool(r['ok']) for r in done)} / {len(done)} cases ok")
    return "\n".join(out)
