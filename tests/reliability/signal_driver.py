"""Runs `hybrid plan ARGS...` in this process with one stage made slow, announcing
on stdout (flushed) when it gets there, so a test can send a signal (or kill -9)
at a known stage. Test helper, not a pytest module.

First argument, one of: ``--slow-load`` (loading blocks: "loading"),
``--slow-keyframes`` (level 2 blocks: "keyframes"), ``--slow-start`` (building the
parser, before any command runs, takes 2 s: "starting"), ``--slow-write`` (the JSON
write takes 3 s: "writing", then "written" once the file is in place). Then
``--own-process`` to run ``main()`` as the ``hybrid`` command does (from
``sys.argv``), not as an in-process call."""

from __future__ import annotations

import signal
import sys
import time

import hybrid.api
import hybrid.io
from hybrid.cli import main


def _patch(stage: str) -> None:
    if stage == "--slow-load":
        def load(*args, **kwargs):
            print("loading", flush=True)
            time.sleep(600)
            raise AssertionError("not interrupted")

        hybrid.api.load = load
    elif stage == "--slow-keyframes":
        from hybrid.lgp.default import DefaultBackend

        def keyframes(self, skeleton, end):
            print("keyframes", flush=True)
            time.sleep(600)
            raise AssertionError("not interrupted")

        DefaultBackend.keyframes = keyframes
    elif stage == "--slow-write":
        orig = hybrid.io.atomic_write_json

        def write(path, obj):
            print("writing", flush=True)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 3.0:  # (a sleep would be cut short by a signal)
                time.sleep(0.05)
            out = orig(path, obj)
            print("written", flush=True)
            return out

        hybrid.io.atomic_write_json = write
    elif stage == "--slow-start":
        from hybrid import cli

        orig_parser = cli.build_parser

        def build_parser():
            print("starting", flush=True)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 2.0:
                time.sleep(0.05)
            return orig_parser()

        cli.build_parser = build_parser
    else:
        raise SystemExit(f"unknown stage {stage}")


if __name__ == "__main__":
    # a background job may have SIGINT ignored; the tests send it on purpose
    signal.signal(signal.SIGINT, signal.default_int_handler)
    _patch(sys.argv[1])
    if sys.argv[2] == "--own-process":  # main() as the `hybrid` command calls it (argv None)
        sys.argv = ["hybrid", *sys.argv[3:]]
        sys.exit(main())
    sys.exit(main(sys.argv[2:]))
