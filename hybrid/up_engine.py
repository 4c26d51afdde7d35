"""hybrid as a unified-planning OneshotPlanner named ``hybrid``.

A unified-planning user can call ``OneshotPlanner(name="hybrid")`` on a plain
(classical) problem after :func:`register` and gets a plan that our own search
found, mapped back to their problem's actions and objects::

    import hybrid.up_engine
    hybrid.up_engine.register()
    with OneshotPlanner(name="hybrid") as planner:
        result = planner.solve(problem)

Why through PDDL text: our symbolic layer grounds from PDDL (it needs the file
text for the movable/support extension and for error locations), so the problem
is written with unified-planning's own ``PDDLWriter`` to a temporary directory
and read back; the writer's name map translates the plan back.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import IO, Any, Callable, Optional

import unified_planning as up
from unified_planning.engines import Engine, PlanGenerationResult
from unified_planning.engines import PlanGenerationResultStatus as Status
from unified_planning.engines.mixins import OneshotPlannerMixin
from unified_planning.model import ProblemKind

ENGINE_NAME = "hybrid"


class HybridPlanner(Engine, OneshotPlannerMixin):
    """Best-first search (h_ff) over our grounded task; options: ``search``,
    ``search_options`` (list of ``key=value``), ``seed``."""

    def __init__(self, search: str = "best-first", search_options: list[str] | None = None,
                 seed: int = 0, **_: Any) -> None:
        Engine.__init__(self)
        OneshotPlannerMixin.__init__(self)
        self._search = search
        self._search_options = list(search_options or [])
        self._seed = seed

    @property
    def name(self) -> str:
        return ENGINE_NAME

    @staticmethod
    def supported_kind() -> ProblemKind:
        kind = ProblemKind(version=2)
        kind.set_problem_class("ACTION_BASED")
        kind.set_typing("FLAT_TYPING")
        kind.set_typing("HIERARCHICAL_TYPING")
        kind.set_conditions_kind("NEGATIVE_CONDITIONS")
        kind.set_conditions_kind("EQUALITIES")
        kind.set_quality_metrics("PLAN_LENGTH")
        return kind

    @staticmethod
    def supports(problem_kind: ProblemKind) -> bool:
        return problem_kind <= HybridPlanner.supported_kind()

    def _solve(self, problem: "up.model.AbstractProblem",
               heuristic: Optional[Callable[["up.model.state.State"], Optional[float]]] = None,
               timeout: Optional[float] = None,
               output_stream: Optional[IO[str]] = None) -> PlanGenerationResult:
        from unified_planning.io import PDDLWriter
        from unified_planning.plans import ActionInstance, SequentialPlan

        from hybrid.api import Problem, plan
        from hybrid.symbolic import load_task

        t0 = time.perf_counter()
        writer = PDDLWriter(problem)
        with tempfile.TemporaryDirectory(prefix="hybrid-up-") as tmp:
            d, p = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
            writer.write_domain(str(d))
            writer.write_problem(str(p))
            task = load_task(d, p)
        sol = plan(Problem(task=task), search=self._search, search_options=self._search_options,
                   seed=self._seed, time_limit=timeout)
        meta = {"search": str(sol.search.get("strategy")), "time_s": f"{time.perf_counter() - t0:.4f}",
                "stop_reason": sol.stop_reason}
        if not sol.feasible:
            status = Status.TIMEOUT if sol.stop_reason == "time-limit" else Status.UNSOLVABLE_INCOMPLETELY
            return PlanGenerationResult(status, None, self.name, metrics=meta)
        steps = []
        for text in sol.plan:
            name, *args = text.strip("()").split()
            action = writer.get_item_named(name)
            objs = [writer.get_item_named(a) for a in args]
            steps.append(ActionInstance(action, objs))
        return PlanGenerationResult(Status.SOLVED_SATISFICING, SequentialPlan(steps), self.name,
                                    metrics=meta)


def register(env: "up.environment.Environment | None" = None) -> None:
    """Make ``OneshotPlanner(name="hybrid")`` available in ``env`` (default: the global one).

    unified-planning has no plugin entry points, so registration is one explicit call.
    """
    from unified_planning.environment import get_environment

    env = env or get_environment()
    if ENGINE_NAME not in env.factory.engines:
        env.factory.add_engine(ENGINE_NAME, __name__, "HybridPlanner")
