"""Objectives psi(x(T)) as plugins (entry-point group ``hybrid.objectives``).

An objective turns one symbolic end state's kinematic structure plus the scene
geometry into the end-state NLP (sos / eq / ineq terms over the end-space
variables) and a structural reward r; level 1 reports ``score = r - f`` with f
the sum of squares at the optimum. This package holds only the plugins
(:mod:`~hybrid.objectives.tower`, :mod:`~hybrid.objectives.cup`), their base
class (:class:`~hybrid.objectives.base.Objective`: what writing one takes) and
their registry; the machinery they build on (end space, blocks, psi as an NLP)
is level 1's, in :mod:`hybrid.lgp.level1`.
"""

from __future__ import annotations

from typing import Any

from hybrid.objectives.registry import (
    ObjectiveRegistry,
    available_objectives,
    default_registry,
    get_objective,
    parse_params,
)

__all__ = [
    "Objective", "ObjectiveRegistry", "available_objectives", "default_registry", "get_objective",
    "parse_params",
]


def __getattr__(name: str) -> Any:
    # the base class pulls in level 1's NLP (scipy.sparse): only when asked for, so that
    # reading the registry (the CLI, api.load) stays cheap
    if name == "Objective":
        from hybrid.objectives.base import Objective

        return Objective
    raise AttributeError(f"module 'hybrid.objectives' has no attribute '{name}'")
