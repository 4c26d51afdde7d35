"""The `hybrid` command line: a thin layer over the Python API.

Each sub-command lives in its own module in this package exposing
``add_parser(subparsers)``; the parser sets ``func(args) -> int``. Command modules
must import heavy dependencies inside ``func`` so ``hybrid --help`` stays fast.
Errors the user caused (:class:`hybrid.errors.InputError`) print one line and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import time

from hybrid import __version__
from hybrid.errors import EXIT_INPUT, EXIT_INTERRUPTED, HybridError

COMMANDS = ("check", "plan", "validate", "export", "generate", "bench", "sweep")

EPILOG = """examples:
  hybrid check pddl/tower/domain.pddl pddl/tower/tower-12-s0.pddl --scene geometry/tower-12-s0.yaml
  hybrid plan pddl/tower/domain.pddl pddl/tower/tower-6-s0.pddl --scene geometry/tower-6-s0.yaml \\
      --json out/report.json --png out/tower-6.png
  hybrid validate pddl/tower/domain.pddl pddl/tower/tower-6-s0.pddl out/report.json
  hybrid generate tower --objects 12 --seed 0 --out out/
  hybrid bench symbolic --json out/symbolic.json
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hybrid",
        description="Logic-Geometric Programming planner: PDDL + geometry -> plan, end state, path.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"hybrid {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"hybrid.cli.{name}")
        except ModuleNotFoundError as exc:  # a command not built yet
            if exc.name != f"hybrid.cli.{name}":
                raise
            continue
        module.add_parser(sub)
    return parser


def process_start() -> float:
    """The process's start on the ``time.perf_counter`` clock, so a budget can count
    from it (what a user's ``timeout S`` or a scheduler counts). Linux: from
    ``/proc/self/stat`` (10 ms ticks, since boot); elsewhere: now (the budget then
    leaves out the interpreter's start and the imports so far)."""
    now = time.perf_counter()
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        start_ticks = int(fields[19])  # field 22 of stat(5); two are before ")"
        elapsed = time.clock_gettime(time.CLOCK_BOOTTIME) - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return now
    if not 0 <= elapsed < 3600 * 24 * 365:
        return now
    return now - elapsed


class _EarlySignals:
    """SIGINT and SIGTERM received while the process starts (the imports and the
    parser take about a second), before a command sets up its own handling:
    `timeout 1 hybrid plan ...` used to end with no report. Recorded, then either
    handed to ``hybrid plan`` (``args.early_signals``: it reports an interruption
    while loading) or, for every other command, delivered as they would have been."""

    def __init__(self) -> None:
        self.got: list[int] = []
        self._old: dict[int, object] = {}

    def _record(self, signum: int, frame: object) -> None:
        self.got.append(signum)

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            prev = signal.getsignal(sig)
            if prev == signal.SIG_IGN:  # (a background job's SIGINT stays ignored)
                continue
            self._old[sig] = prev
            signal.signal(sig, self._record)

    def restore(self) -> None:
        """The previous handlers back, where a command has not replaced ours since."""
        for sig, prev in self._old.items():
            if signal.getsignal(sig) == self._record:
                signal.signal(sig, prev)  # type: ignore[arg-type]

    def release(self) -> None:
        """Restore, then deliver a signal that came meanwhile as it would have been."""
        self.restore()
        if self.got:
            os.kill(os.getpid(), self.got[0])


def main(argv: list[str] | None = None) -> int:
    """Run one command. ``args.started`` is when the budget of ``--time-limit``
    begins: the process's start for a real command line (``argv`` None), the call
    itself for an in-process call with an ``argv`` list (a test, a notebook), where
    the process may have started long before."""
    started = process_start() if argv is None else time.perf_counter()
    early = _EarlySignals()
    if argv is None and threading_main():
        early.install()
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        args.started = started
        args.started_at = started  # the name the PDDL side reads
        args.own_process = argv is None  # the `hybrid` command, not a call from Python
        args.early_signals = early.got  # (the same list: a signal until plan's handlers count)
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_INPUT
        try:
            if args.command != "plan":
                early.release()
            return int(args.func(args) or 0)
        except HybridError as exc:
            print(f"hybrid {args.command}: error: {exc}", file=sys.stderr)
            return EXIT_INPUT
        except KeyboardInterrupt:
            print(f"hybrid {args.command}: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
    finally:
        early.restore()


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
