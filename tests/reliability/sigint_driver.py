"""Runs `hybrid plan ARGS...` in this process, announcing on stdout (flushed) when
the search has its first non-empty best candidate ("best") and, with ``--slow-keyframes`` as
the first argument, when level 2 starts ("keyframes", which then blocks), so a
test can send SIGINT at a known stage. Test helper, not a pytest module."""

from __future__ import annotations

import signal
import sys
import time

import hybrid.api
from hybrid.cli import main


def _announcer():
    said = set()

    def obs(event):
        if (getattr(event, "kind", None) == "new-best" and event.skeleton
                and "best" not in said):
            said.add("best")
            print("best", flush=True)

    return obs


def _patch(slow_keyframes: bool) -> None:
    orig = hybrid.api.plan

    def plan(*args, **kwargs):
        kwargs["observers"] = (*kwargs.get("observers", ()), _announcer())
        return orig(*args, **kwargs)

    hybrid.api.plan = plan
    if slow_keyframes:
        from hybrid.lgp.default import DefaultBackend

        def keyframes(self, skeleton, end):
            print("keyframes", flush=True)
            time.sleep(600)
            raise AssertionError("not interrupted")

        DefaultBackend.keyframes = keyframes


if __name__ == "__main__":
    # A shell that starts a job in the background (nohup, `&` without job control)
    # makes its children ignore SIGINT, and Python then installs no KeyboardInterrupt
    # handler; the tests send SIGINT on purpose, so take the normal handler back.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    argv = sys.argv[1:]
    slow = bool(argv) and argv[0] == "--slow-keyframes"
    _patch(slow)
    sys.exit(main(argv[1:] if slow else argv))
