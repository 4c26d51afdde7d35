"""The executor interface and the local process pool (the default).

An executor runs work units (:mod:`hybrid.scale.units`) somewhere and hands
back rows. Two calls: ``submit(unit) -> Future`` (of the unit's row) for
callers that schedule themselves, and ``map_unordered(units)`` -- rows as they
finish, in completion order -- which is what a sweep uses. ``map_unordered``
never raises for a unit: a unit that raises is a failed row (written by the
worker), and a worker that *dies* (killed, ``os._exit``, out of memory) is a
failed row written here.

Why the pool is rebuilt on a death: ``concurrent.futures.ProcessPoolExecutor``
marks itself broken when a worker dies and fails every pending future with
``BrokenProcessPool``, without saying whose work killed it. We keep at most
``workers`` units in flight, so the suspects are those in flight; with one
suspect it is the culprit, with several each is re-run *alone* on a fresh pool
(a death then names its unit exactly, and the innocent ones finish). Processes
use the ``spawn`` start method: no fork of a parent holding threads or locks,
and the same behaviour on Linux and macOS.

Workers die with the driver: a driver killed by SIGKILL (or anything it cannot
clean up after) used to leave its workers and the resource tracker alive,
blocked on a pipe, about 160 MB each. Each worker runs :func:`die_with_parent`
first: on Linux the kernel sends it SIGKILL when the driver dies
(``PR_SET_PDEATHSIG``), and everywhere a watch thread exits it when its parent
changes. SIGTERM of the driver is handled like Ctrl-C by ``hybrid sweep``
(the pool is killed, finished rows kept).

``timeout`` (seconds per unit, counted from its submission, so the first units
of a fresh pool include the workers' start-up): a unit past it gets a failed
row; its pool is killed (a process pool cannot stop one task) and the other
units in flight are re-run as above.
"""

from __future__ import annotations

import multiprocessing
import time
from collections import deque
from collections.abc import Generator, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, Self

from hybrid.errors import InputError
from hybrid.scale.units import execute, failed_row

DIED = "worker process died"


def die_with_parent(parent: int, kernel_signal: bool = True) -> None:
    """Pool-worker initializer: end this process when ``parent`` (the driver) dies.

    ``kernel_signal``: also ask Linux for SIGKILL at the parent's death (immediate,
    even while a unit holds the GIL in C code). The kernel ties that to the parent
    *thread* that started the worker, so the driver asks for it only when it starts
    workers from its main thread, which lives as long as the driver. The watch
    thread (twice a second: has the parent changed?) is the portable fallback."""
    import os
    import threading

    if kernel_signal:
        try:
            import ctypes
            import signal as _signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(_signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # not Linux
            pass
    if os.getppid() != parent:  # it died before we got here
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="hybrid-parent-watch", daemon=True).start()


class Executor(Protocol):
    """Where units run. ``workers`` is the parallelism the executor aims at."""

    name: str
    workers: int

    def submit(self, unit: Any) -> Future: ...

    def map_unordered(self, units: Iterable[Any]) -> Iterator[dict[str, Any]]: ...

    def close(self) -> None: ...

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...


class LocalExecutor:
    """A process pool on this machine (standard library, spawn context)."""

    name = "local"

    def __init__(self, workers: int = 2, timeout: float | None = None) -> None:
        if workers < 1:
            raise InputError(f"--workers must be >= 1, got {workers}", field="--workers")
        if timeout is not None and not timeout > 0:
            raise InputError(f"--unit-timeout must be > 0, got {timeout}", field="--unit-timeout")
        self.workers = workers
        self.timeout = timeout
        self._ctx = multiprocessing.get_context("spawn")
        self._pool: ProcessPoolExecutor | None = None
        self.restarts = 0

    # --- pool lifetime -------------------------------------------------------------
    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            import os
            import threading

            main = threading.current_thread() is threading.main_thread()
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                             initializer=die_with_parent,
                                             initargs=(os.getpid(), main))
        return self._pool

    def _restart(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            self.restarts += 1

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Stop now (Ctrl-C): kill the workers instead of waiting for their units."""
        pool = self._pool
        self._pool = None
        if pool is None:
            return
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.kill()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        if len(exc) > 1 and isinstance(exc[1], KeyboardInterrupt):
            self.terminate()
        else:
            self.close()

    # --- the interface -------------------------------------------------------------
    def submit(self, unit: Any) -> Future:
        """A future of the unit's row (it may raise ``BrokenProcessPool`` if a worker
        dies: ``map_unordered`` handles that, direct callers must)."""
        return self._get_pool().submit(execute, unit)

    def map_unordered(self, units: Iterable[Any]) -> Iterator[dict[str, Any]]:
        todo: Iterator[Any] = iter(units)
        suspects: deque[Any] = deque()
        inflight: dict[Future, tuple[Any, bool, float]] = {}  # future -> (unit, alone?, start)
        expired: set[int] = set()  # id() of units past the timeout (their pool is killed)
        exhausted = False
        while True:
            # fill: suspects run one at a time, alone; others up to `workers` at once
            if suspects:
                if not inflight:
                    u = suspects.popleft()
                    inflight[self.submit(u)] = (u, True, time.perf_counter())
            else:
                while not exhausted and len(inflight) < self.workers:
                    try:
                        u = next(todo)
                    except StopIteration:
                        exhausted = True
                        break
                    try:
                        f = self.submit(u)
                    except BrokenProcessPool:
                        # broken between our checks: retry this one on a fresh pool
                        self._restart()
                        f = self.submit(u)
                    inflight[f] = (u, False, time.perf_counter())
            if not inflight:
                if exhausted and not suspects:
                    return
                continue
            wait_s = None
            if self.timeout is not None:
                first = min(t for _, _, t in inflight.values())
                wait_s = max(0.0, first + self.timeout - time.perf_counter())
            done, _ = wait(list(inflight), timeout=wait_s, return_when=FIRST_COMPLETED)
            if not done:  # a unit ran past the timeout: kill the pool, settle below
                now = time.perf_counter()
                expired |= {id(u) for u, _, t in inflight.values()
                            if now - t >= self.timeout}  # type: ignore[operator]
                self._kill_workers()
                done, _ = wait(list(inflight), timeout=30, return_when=FIRST_COMPLETED)
            broken = False
            before = len(suspects)
            for f in done:
                unit, alone, _t = inflight.pop(f)
                row = yield from self._settle(f, unit, alone, expired, suspects)
                broken |= row is None
            if broken:
                # every other future of the broken pool fails too: collect them
                for f in list(inflight):
                    unit, _alone, _t = inflight.pop(f)
                    yield from self._settle(f, unit, False, expired, suspects)
                if len(suspects) - before == 1:
                    # the only unit in flight killed its worker: no need to re-run it
                    yield failed_row(suspects.pop(), f"{DIED} (pool restarted)",
                                     executor=self.name)
                self._restart()

    def _settle(self, f: Future, unit: Any, alone: bool, expired: set[int],
                suspects: deque[Any]) -> Generator[dict[str, Any], None, dict[str, Any] | None]:
        """Yield the row of a finished future; None (and a suspect) for a broken pool."""
        try:
            row = f.result()
        except BrokenProcessPool as exc:
            if id(unit) in expired:
                row = failed_row(unit, f"timed out after {self.timeout:g} s (worker killed)",
                                 executor=self.name)
                yield row
                return None
            if alone:
                yield failed_row(unit, f"{DIED}: {exc}", executor=self.name)
            else:
                suspects.append(unit)
            return None
        except Exception as exc:  # noqa: BLE001 -- e.g. the unit could not be pickled
            row = failed_row(unit, f"{type(exc).__name__}: {exc}")
        row.setdefault("executor", self.name)
        yield row
        return row

    def _kill_workers(self) -> None:
        pool = self._pool
        for p in list(getattr(pool, "_processes", {}).values()) if pool else []:
            if p.is_alive():
                p.kill()


class InlineExecutor:
    """Runs units in this process, one after the other: for debugging and tests
    (a unit that kills its process kills the caller too)."""

    name = "inline"
    workers = 1

    def submit(self, unit: Any) -> Future:
        f: Future = Future()
        f.set_result(execute(unit))
        return f

    def map_unordered(self, units: Iterable[Any]) -> Iterator[dict[str, Any]]:
        for u in units:
            row = execute(u)
            row.setdefault("executor", self.name)
            yield row

    def close(self) -> None:
        pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def make_executor(kind: str = "local", workers: int = 2, address: str | None = None,
                  timeout: float | None = None) -> Any:
    """``local`` (process pool), ``ray`` (needs ``pip install hybrid[ray]``) or
    ``inline``; ``timeout``: seconds per unit before its worker is killed."""
    if kind == "local":
        if address:
            raise InputError("--address is for --executor ray", field="--address")
        return LocalExecutor(workers, timeout)
    if kind == "inline":
        return InlineExecutor()
    if kind == "ray":
        from hybrid.scale.ray_executor import RayExecutor

        return RayExecutor(workers, address=address, timeout=timeout)
    raise InputError(f"unknown executor '{kind}'; expected local or ray", field="--executor")
