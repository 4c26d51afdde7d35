"""Events a search emits to its observers (it never prints).

Observers are plain callables ``observer(event) -> None`` (a rerun logger, a
progress bar, a JSON trace). Events are small frozen dataclasses, the only
channel there is: search's own, ``Refined`` from :func:`hybrid.api.plan`, and the
two a logging backend proxy emits (``EndStateSolved``, ``LevelTrace``). ``kind``
names them for consumers that dispatch on a string, ``as_dict()`` gives a
JSON-ready form. Skeletons are tuples of ground action indices
(``task.action_name`` names them), so events stay cheap to build and to store.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

Skeleton = tuple[int, ...]


@dataclass(frozen=True)
class SearchEvent:
    kind: ClassVar[str] = "event"

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["kind"] = self.kind
        return d


@dataclass(frozen=True)
class Expanded(SearchEvent):
    """A node's children were generated (best-first, beam) or one was added (MCTS)."""

    kind: ClassVar[str] = "expanded"
    skeleton: Skeleton
    children: int
    expansion: int  # running count


@dataclass(frozen=True)
class Scored(SearchEvent):
    """Level 1 (``backend.end_state``) was asked about a skeleton."""

    kind: ClassVar[str] = "scored"
    skeleton: Skeleton
    score: float
    feasible: bool
    cached: bool
    evaluation: int  # running count of end_state calls


@dataclass(frozen=True)
class NewBest(SearchEvent):
    """A feasible candidate better than every earlier one."""

    kind: ClassVar[str] = "new-best"
    skeleton: Skeleton
    score: float
    evaluation: int


@dataclass(frozen=True)
class Pruned(SearchEvent):
    """A node dropped without expansion: dead end (h = inf), duplicate, out of beam,
    infeasible end state."""

    kind: ClassVar[str] = "pruned"
    skeleton: Skeleton
    reason: str


@dataclass(frozen=True)
class Refined(SearchEvent):
    """A candidate after levels 2/3 (emitted by ``hybrid.api.plan``, not by search):
    ``outcome`` is ``feasible``, ``keyframes infeasible`` or ``path infeasible``,
    ``status`` the failing level's reason."""

    kind: ClassVar[str] = "refined"
    skeleton: Skeleton
    score: float
    outcome: str
    status: str
    index: int  # 1 for the first candidate refined


@dataclass(frozen=True)
class Finished(SearchEvent):
    kind: ClassVar[str] = "finished"
    strategy: str
    stop_reason: str
    expanded: int
    evaluated: int
    best_score: float | None
    time_s: float


@dataclass(frozen=True)
class EndStateSolved(SearchEvent):
    """Level 1's result for a skeleton, as a logging backend proxy saw it (with poses)."""

    kind: ClassVar[str] = "end-state"
    skeleton: Skeleton
    result: Any  # hybrid.lgp.backend.EndStateResult (search does not import lgp)


@dataclass(frozen=True)
class LevelTrace(SearchEvent):
    """One level-2/3 solve of one candidate: its solver iterations (``history``)."""

    kind: ClassVar[str] = "level-trace"
    level: str  # keyframes | path
    candidate: int  # 1 for the first candidate refined
    history: tuple[dict[str, Any], ...]
    feasible: bool


Observer = Callable[[SearchEvent], None]
