"""Work units that misbehave on purpose, for testing executors and sweeps.

They live in the package (not under ``tests/``) because a spawned pool worker
or a Ray worker must import them by module name, and workers do not inherit
the test runner's ``sys.path`` tweaks.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class FaultUnit:
    """``mode``: ``ok`` (returns ``value``), ``raise`` (ValueError), ``exit``
    (``os._exit(3)``: the worker vanishes) or ``kill`` (SIGKILL to itself).
    ``delay`` seconds of sleep first, so units overlap in a pool."""

    name: str
    mode: str = "ok"
    value: int = 0
    delay: float = 0.0

    @property
    def key(self) -> str:
        return f"fault|{self.name}|{self.mode}|{self.value}"

    def describe(self) -> dict[str, Any]:
        return {"key": self.key, "instance": self.name, "strategy": "fault", "seed": self.value}

    def run(self) -> dict[str, Any]:
        if self.delay:
            time.sleep(self.delay)
        if self.mode == "raise":
            raise ValueError(f"unit {self.name} raised on purpose")
        if self.mode == "exit":
            os._exit(3)
        if self.mode == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
            time.sleep(10)  # pragma: no cover - the signal is not delivered instantly
        return {"value": self.value * 2, "pid": os.getpid()}
