"""Goal-directed heuristics by name, for best-first and beam on plain PDDL.

The heuristics themselves live in :mod:`hybrid.symbolic.heuristics` (they need
the task's grounded internals); this adapter only maps option values to them,
importing lazily so strategies load without the symbolic layer's cost.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from hybrid.errors import InputError

if TYPE_CHECKING:
    from hybrid.search.core import SymbolicTask
    from hybrid.symbolic.task import Task

GOAL_HEURISTICS = ("ff", "add", "blind")


def make_heuristic(name: str, task: SymbolicTask) -> Callable[[Any], float]:
    """``h(state) -> float`` (``inf`` marks a dead end)."""
    if name == "blind":
        return lambda state: 0.0
    if name not in GOAL_HEURISTICS:
        raise InputError(f"unknown heuristic '{name}'; valid: {', '.join(GOAL_HEURISTICS)}",
                         field="heuristic")
    try:
        from hybrid.symbolic import heuristics as hs
    except ImportError as exc:  # pragma: no cover - the symbolic layer is part of the package
        raise InputError(f"heuristic '{name}' needs hybrid.symbolic.heuristics: {exc}",
                         field="heuristic") from exc
    from hybrid.symbolic.task import Task

    if not isinstance(task, Task):
        raise InputError(f"heuristic '{name}' needs a grounded PDDL task (hybrid.symbolic.load_task)",
                         field="heuristic")
    fn = hs.h_ff if name == "ff" else hs.h_add
    grounded = task
    return lambda state: float(fn(grounded, state))


def make_ff_helpful(task: Task, unit: bool = False
                    ) -> Callable[[Any], tuple[float, frozenset[int]]]:
    """``state -> (h_ff, helpful actions)`` for searches with preferred operators;
    ``unit``: h_ff counts actions, not their costs (lama-first's ``cost_type=one``)."""
    from hybrid.symbolic import heuristics as hs

    return lambda state: hs.h_ff_helpful(task, state, unit)
