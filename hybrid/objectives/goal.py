"""The goal objective: reach the PDDL goal with a stable end state, by the shortest plan.

What a domain without a ``;; hybrid: objective`` declaration gets when it is planned
with a scene (:func:`hybrid.objectives.registry.default_objective`): its goal is what
the user asked for, so the end state only has to exist and stand — psi is the
stable-structure block set (supports, separation, static stability) — and no reward
prefers one goal state over another. Score = -f - action cost, so among goal plans
with feasible end states the cheapest wins (an undeclared tower reward made search
stack a shelf's boxes into whatever was tallest).
"""

from __future__ import annotations

from hybrid.lgp.level1.space import EndSpace
from hybrid.objectives.structure import StableStructureObjective
from hybrid.symbolic.kinematics import KinematicStructure


class GoalObjective(StableStructureObjective):
    """``goal`` in the ``hybrid.objectives`` group. Options: any field of
    :class:`hybrid.lgp.level1.stable.StructureParams`."""

    name = "goal"

    def reward(self, structure: KinematicStructure, space: EndSpace | None = None) -> float:
        return 0.0
