"""Plain PDDL through the search layer: plans as unified-planning plans, validated.

A skeleton's action names (``"(pick-up b1)"``) are mapped back to the
unified-planning problem the task was read from (``task.up_problem``), so a
plan found by our own grounding and search is checked by an independent
implementation: unified-planning's ``sequential_plan_validator``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hybrid.errors import InputError

if TYPE_CHECKING:
    from hybrid.symbolic.task import Task


def _split(name: str) -> list[str]:
    inner = name.strip()
    if inner.startswith("(") and inner.endswith(")"):
        inner = inner[1:-1]
    parts = inner.split()
    if not parts:
        raise InputError(f"empty action name {name!r}")
    return parts


def up_plan(task: Task, skeleton: Sequence[int]) -> Any:
    """A ``unified_planning.plans.SequentialPlan`` of the skeleton's ground actions."""
    from unified_planning.plans import ActionInstance, SequentialPlan

    problem = task.up_problem
    actions = {a.name.lower(): a for a in problem.actions}
    objects = {o.name.lower(): o for o in problem.all_objects}
    steps = []
    for a in skeleton:
        name = task.action_name(a)
        head, *args = _split(name)
        act = actions.get(head.lower())
        if act is None:
            raise InputError(f"action {name!r} has no schema '{head}' in the PDDL problem")
        try:
            params = [objects[x.lower()] for x in args]
        except KeyError as e:
            raise InputError(f"action {name!r}: unknown object {e.args[0]!r}") from None
        steps.append(ActionInstance(act, params))
    return SequentialPlan(steps, problem.environment)


@dataclass
class Validation:
    valid: bool
    reason: str = ""


#: who checked a plan, by what the problem has (for reports)
UP_VALIDATOR = "unified-planning sequential_plan_validator"
LIFTED_VALIDATOR = "hybrid lifted check on the pddl package's parse"


def validator_name(task: Task) -> str:
    return LIFTED_VALIDATOR if "derived predicates" in task.features else UP_VALIDATOR


def validate_plan(task: Task, skeleton: Sequence[int]) -> Validation:
    """Check a plan with unified-planning's sequential plan validator, or, where
    unified-planning cannot represent the problem (derived predicates), with
    :mod:`hybrid.symbolic.lifted_check` -- both independent of our grounder."""
    if "derived predicates" in task.features:
        from hybrid.symbolic.lifted_check import verdict

        return Validation(*verdict(task.domain_path, task.problem_path,
                                   [task.action_name(a) for a in skeleton]))
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.shortcuts import PlanValidator

    problem = task.up_problem
    problem.environment.credits_stream = None
    plan = up_plan(task, skeleton)
    with PlanValidator(name="sequential_plan_validator",
                       problem_kind=problem.kind) as validator:
        res = validator.validate(problem, plan)
    ok = res.status == ValidationResultStatus.VALID
    return Validation(ok, "" if ok else str(getattr(res, "reason", None) or res.status))
