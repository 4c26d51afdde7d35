"""Objectives psi(x(T)) as plugins (entry-point group ``hybrid.objectives``).

An objective turns one symbolic end state's kinematic structure plus the scene
geometry into the end-state NLP (sos / eq / ineq terms over the end-space
variables) and a structural reward r; level 1 reports ``score = r - f`` with f
the sum of squares at the optimum.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from hybrid.objectives.geometry import Body, Geometry, geometry_from_scene
from hybrid.objectives.registry import (
    ObjectiveRegistry,
    available_objectives,
    default_registry,
    get_objective,
    parse_params,
)
from hybrid.objectives.space import EndSpace, build_space
from hybrid.symbolic.kinematics import KinematicStructure


@runtime_checkable
class Objective(Protocol):
    """What level 1 needs of an objective.

    Optional hooks, used when present: ``admissible(structure, geometry) -> str | None``
    (a reason to reject an end state before anything is built, e.g. the cup is
    held) and ``precheck(space) -> str | None`` (a structural proof that psi's
    constraints cannot hold, e.g. two posts that cannot fit under one board).
    Options arrive as keyword arguments of the constructor (strings from the
    CLI's ``--objective-opt key=value``; :func:`parse_params` converts them).
    """

    name: str

    def build(self, structure: KinematicStructure, geometry: Geometry,
              space: EndSpace | None = None):
        """psi of ``structure`` as an NLP over ``space`` (built when None)."""
        ...

    def reward(self, structure: KinematicStructure, space: EndSpace | None = None) -> float:
        """Structural reward r (score = r - f)."""
        ...


__all__ = [
    "Body", "EndSpace", "Geometry", "KinematicStructure", "Objective", "ObjectiveRegistry",
    "available_objectives", "build_space", "default_registry", "geometry_from_scene",
    "get_objective", "parse_params",
]
