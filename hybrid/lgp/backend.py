"""The interface between search and geometry: a geometric backend.

Search strategies only see this Protocol, so they work with the default
three-level KOMO backend, with the symbolic-only backend (plain PDDL, no scene),
or with a user's own. A *skeleton* is the sequence of ground action indices
a_1..a_K from the task's initial state (``Task.action_name`` names them).

Level 1 depends only on the symbolic end state's kinematic structure, so
backends cache it by ``KinematicStructure.key()``.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass
class LevelResult:
    """Common fields of every level's result."""

    feasible: bool
    cost: float  # the level's sos cost f (lower is better)
    max_eq: float = 0.0
    max_ineq: float = 0.0
    time_s: float = 0.0
    iterations: int = 0
    evaluations: int = 0
    status: str = ""  # why it failed, when it did ('infeasible', 'numerical-fault: NaN in ...')


@dataclass
class EndStateResult(LevelResult):
    """Level 1: the optimized final configuration x(T) in X*(a_1:K).

    ``score`` is what search maximizes (for the tower: r - f); ``poses`` maps
    each object name to a 7-vector (x, y, z, qw, qx, qy, qz) in the world frame.
    """

    score: float = float("-inf")
    reward: float = 0.0  # r (tower: 10 h + S)
    poses: dict[str, np.ndarray] = field(default_factory=dict)
    terms: dict[str, float] = field(default_factory=dict)  # objective terms, for reports
    cached: bool = False
    # equal for end states that are one geometry up to exchanging identical objects
    # (KinematicStructure.shape_key): search keeps one candidate per key; None: per state
    shape_key: Any = None


@dataclass
class KeyframesResult(LevelResult):
    """Level 2: one configuration per kinematic switch (K+1 rows incl. x_0).

    ``final_poses`` are the end state's object poses the keyframes were built for
    (level 3's place targets); ``history`` the solver's outer iterations."""

    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    poses: list[dict[str, np.ndarray]] = field(default_factory=list)
    final_poses: dict[str, np.ndarray] = field(default_factory=dict)
    history: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class PathResult(LevelResult):
    """Level 3: the full path, ``steps_per_phase`` configurations per action.

    ``q`` starts with the start configuration (row 0), then each phase's slices
    (``phase_steps``; every phase ends at rest on its keyframe). ``held`` names the
    object in the gripper per row (None: nothing), ``joint_names`` the columns of q.
    ``phases`` says per phase how it was solved (the attempts tried).

    ``dof_names`` names every column of q; ``robot_dofs`` are the columns a robot
    executes (the manipulation frame is virtual); ``times`` (s, per row) and
    ``velocities``/``accelerations`` (per row, robot_dofs columns) time the path
    within the joints' drive limits (hybrid.motion.timing); None when untimed."""

    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    steps_per_phase: int = 0
    poses: list[dict[str, np.ndarray]] = field(default_factory=list)
    held: list[str | None] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)
    phase_steps: list[int] = field(default_factory=list)
    phases: list[dict[str, Any]] = field(default_factory=list)
    history: list[dict[str, Any]] = field(default_factory=list)
    dof_names: list[str] = field(default_factory=list)
    robot_dofs: list[int] = field(default_factory=list)
    times: np.ndarray | None = None
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None


@runtime_checkable
class Backend(Protocol):
    """What search asks of geometry.

    Besides the three levels, a backend *declares* what callers may rely on
    (:class:`BackendBase` gives each a default, so callers never probe for them):
    ``symbolic_only`` (no geometric objective: goal states end search, as in plain
    PDDL), ``cache_key`` / ``structure_result`` / ``charge`` (level 1 shared between
    skeletons that reach one end structure, the skeleton's own action cost added
    per skeleton) and ``build_order`` (the order levels 2/3 run a candidate in)."""

    name: str
    symbolic_only: bool

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:
        """Level 1 for the state the skeleton ends in (fast, cached)."""
        ...

    def keyframes(self, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
        """Level 2: switch configurations consistent with ``end``."""
        ...

    def path(self, skeleton: Sequence[int], keyframes: KeyframesResult) -> PathResult:
        """Level 3: a smooth path initialized from ``keyframes``."""
        ...

    def stats(self) -> dict[str, Any]:
        """Counters for reports (evaluations, cache hits, time per level)."""
        ...

    def cache_key(self, skeleton: Sequence[int]) -> Hashable | None:
        """What level 1 depends on, less the skeleton's own cost (None: unshared)."""
        ...

    def structure_result(self, skeleton: Sequence[int]) -> EndStateResult:
        """Level 1 for ``cache_key(skeleton)``, without this skeleton's action cost."""
        ...

    def charge(self, result: EndStateResult, skeleton: Sequence[int]) -> EndStateResult:
        """``result`` (of ``structure_result``) with ``skeleton``'s own cost added."""
        ...

    def build_order(self, skeleton: Sequence[int], end: EndStateResult) -> tuple[int, ...]:
        """The skeleton levels 2/3 should run (the same end state)."""
        ...


class BackendBase:
    """The declared abilities' defaults: nothing shared, the order as found.

    Subclass it (or :class:`BackendProxy`) and override what the backend can do;
    :func:`complete` adds these defaults to a backend written against the three
    levels alone."""

    name: str = "backend"
    symbolic_only: bool = False

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:  # pragma: no cover
        raise NotImplementedError

    def keyframes(self, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
        raise NotImplementedError  # pragma: no cover

    def path(self, skeleton: Sequence[int], keyframes: KeyframesResult) -> PathResult:
        raise NotImplementedError  # pragma: no cover

    def stats(self) -> dict[str, Any]:
        return {}

    def cache_key(self, skeleton: Sequence[int]) -> Hashable | None:
        return None

    def structure_result(self, skeleton: Sequence[int]) -> EndStateResult:
        return self.end_state(skeleton)

    def charge(self, result: EndStateResult, skeleton: Sequence[int]) -> EndStateResult:
        return result

    def build_order(self, skeleton: Sequence[int], end: EndStateResult) -> tuple[int, ...]:
        return tuple(skeleton)


class BackendProxy(BackendBase):
    """A backend wrapping another (a logger, a cache view): every level and every
    declared ability goes to ``inner`` unless the proxy overrides it."""

    def __init__(self, inner: Any) -> None:
        self.inner = complete(inner)
        self.name = self.inner.name
        self.symbolic_only = self.inner.symbolic_only

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:
        return self.inner.end_state(skeleton)

    def keyframes(self, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
        return self.inner.keyframes(skeleton, end)

    def path(self, skeleton: Sequence[int], keyframes: KeyframesResult) -> PathResult:
        return self.inner.path(skeleton, keyframes)

    def stats(self) -> dict[str, Any]:
        return self.inner.stats()

    def cache_key(self, skeleton: Sequence[int]) -> Hashable | None:
        return self.inner.cache_key(skeleton)

    def structure_result(self, skeleton: Sequence[int]) -> EndStateResult:
        return self.inner.structure_result(skeleton)

    def charge(self, result: EndStateResult, skeleton: Sequence[int]) -> EndStateResult:
        return self.inner.charge(result, skeleton)

    def build_order(self, skeleton: Sequence[int], end: EndStateResult) -> tuple[int, ...]:
        return self.inner.build_order(skeleton, end)


_ABILITIES = ("name", "symbolic_only", "stats", "cache_key", "structure_result", "charge",
              "build_order")


class _Completed(BackendProxy):
    """A backend that declares only some abilities, with the defaults for the rest."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", "backend")
        self.symbolic_only = bool(getattr(inner, "symbolic_only", False))
        base = BackendBase()
        for ability in ("stats", "cache_key", "structure_result", "charge", "build_order"):
            fn = getattr(inner, ability, None)
            if fn is None:
                fn = getattr(base, ability)
                if ability == "structure_result":
                    fn = inner.end_state
            setattr(self, ability, fn)


def complete(backend: Any) -> Any:
    """``backend`` with every declared ability: itself when it has them all (a
    :class:`BackendBase`), else wrapped with the defaults for the missing ones.
    The one place a backend is inspected; everything downstream calls the abilities."""
    if backend is None or isinstance(backend, BackendBase) or all(
            hasattr(backend, a) for a in _ABILITIES):
        return backend
    return _Completed(backend)
