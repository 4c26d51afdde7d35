"""A live progress line on stderr while search runs (rich), fed as an observer."""

from __future__ import annotations

import time

from hybrid.search.events import NewBest, Scored, SearchEvent


class SearchProgress:
    def __init__(self, time_limit: float | None = None) -> None:
        from rich.console import Console
        from rich.live import Live

        self._t0 = time.perf_counter()
        self._evals = 0
        self._best: float | None = None
        self._limit = time_limit
        self._live = Live("", console=Console(stderr=True), refresh_per_second=8, transient=True)
        self._live.start()

    def __call__(self, event: SearchEvent) -> None:
        if isinstance(event, Scored):
            self._evals += 1
        elif isinstance(event, NewBest):
            self._best = float(event.score)
        el = time.perf_counter() - self._t0
        budget = f"/{self._limit:.0f}" if self._limit else ""
        best = "-" if self._best is None else f"{self._best:.3f}"
        self._live.update(f"searching  {el:5.1f}{budget} s   end states {self._evals}   best {best}")

    def close(self) -> None:
        self._live.stop()
