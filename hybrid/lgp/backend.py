"""The interface between search and geometry: a geometric backend.

Search strategies only see this Protocol, so they work with the default
three-level KOMO backend, with the symbolic-only backend (plain PDDL, no scene),
or with a user's own. A *skeleton* is the sequence of ground action indices
a_1..a_K from the task's initial state (``Task.action_name`` names them).

Level 1 depends only on the symbolic end state's kinematic structure, so
backends cache it by ``KinematicStructure.key()``.
"""

from __future__ import annotations

from collections.abc import Sequence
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
    """What search asks of geometry."""

    name: str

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
