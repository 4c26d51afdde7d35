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

What it supports. Without parameters: symbolic (classical) problems, the kind
:meth:`HybridPlanner.supported_kind` declares. A problem whose goal already holds
in its initial state (or that has none) is refused with ``UNSUPPORTED_PROBLEM``
and a message: that is how a geometric problem arrives here (the tower's goal is
``(handempty)``; its objective lives in the scene and in ``;; hybrid:`` comments of
the PDDL, which unified-planning does not read), and the empty plan a classical
search returns for it used to look like an answer. To solve it geometrically, pass
the files: ``OneshotPlanner(name="hybrid", params={"scene": "geometry/tower-6-s0.yaml",
"domain": "pddl/tower/domain.pddl", "problem": "pddl/tower/tower-6-s0.pddl"})``;
the plan found for them (search, end state, keyframes and path, as ``hybrid plan``)
is mapped onto the unified-planning problem's actions and objects by name.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import unified_planning as up
from unified_planning.engines import Engine, LogLevel, LogMessage, PlanGenerationResult
from unified_planning.engines import PlanGenerationResultStatus as Status
from unified_planning.engines.mixins import OneshotPlannerMixin
from unified_planning.model import ProblemKind

ENGINE_NAME = "hybrid"


PARAMS = ("search", "search_options", "seed", "scene", "domain", "problem", "objective", "levels")


class HybridPlanner(Engine, OneshotPlannerMixin):
    """Best-first search (h_ff) over our grounded task; parameters: ``search``,
    ``search_options`` (list of ``key=value``), ``seed``; for a geometric problem
    ``scene``, ``domain`` and ``problem`` (files), ``objective``, ``levels``. An
    unknown parameter is refused (a typo must not be ignored)."""

    def __init__(self, search: str | None = None, search_options: list[str] | None = None,
                 seed: int = 0, scene: str | None = None, domain: str | None = None,
                 problem: str | None = None, objective: str | None = None, levels: str = "path",
                 **unknown: Any) -> None:
        Engine.__init__(self)
        OneshotPlannerMixin.__init__(self)
        if unknown:
            from hybrid.errors import InputError

            raise InputError(f"unknown parameter(s) of the hybrid engine: {', '.join(sorted(unknown))} "
                             f"(known: {', '.join(PARAMS)})", field=min(unknown))
        if scene is not None and (domain is None or problem is None):
            from hybrid.errors import InputError

            raise InputError("a scene needs the PDDL files that declare its objects and the hybrid "
                             "extension: params domain=FILE and problem=FILE", field="scene")
        self._search = search
        self._search_options = list(search_options or [])
        self._seed = seed
        self._files: tuple[str, str, str] | None = None
        if scene is not None and domain is not None and problem is not None:
            self._files = (domain, problem, scene)
        self._objective = objective
        self._levels = levels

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

    def _solve(self, problem: up.model.AbstractProblem,
               heuristic: Callable[[up.model.state.State], float | None] | None = None,
               timeout: float | None = None,
               output_stream: IO[str] | None = None) -> PlanGenerationResult:
        from unified_planning.io import PDDLWriter

        from hybrid.api import Problem, load, plan
        from hybrid.symbolic import load_task

        t0 = time.perf_counter()
        if self._files is not None:  # geometric: the user's own files, the scene with them
            domain, prob, scene = self._files
            loaded = load(domain, prob, scene=scene, objective=self._objective)
            sol = plan(loaded, search=self._search, search_options=self._search_options,
                       seed=self._seed, time_limit=timeout, levels=self._levels)
            lookup = _by_name(problem)
        else:
            writer = PDDLWriter(problem)
            with tempfile.TemporaryDirectory(prefix="hybrid-up-") as tmp:
                d, p = Path(tmp) / "domain.pddl", Path(tmp) / "problem.pddl"
                writer.write_domain(str(d))
                writer.write_problem(str(p))
                task = load_task(d, p)
            if not task.has_goal or task.is_goal(task.init):
                return PlanGenerationResult(
                    Status.UNSUPPORTED_PROBLEM, None, self.name,
                    log_messages=[LogMessage(LogLevel.ERROR, NOTHING_TO_DO)])
            sol = plan(Problem(task=task), search=self._search or "best-first",
                       search_options=self._search_options, seed=self._seed, time_limit=timeout)
            lookup = writer.get_item_named
        meta = {"search": str(sol.search.get("strategy")), "time_s": f"{time.perf_counter() - t0:.4f}",
                "stop_reason": sol.stop_reason}
        if sol.objective is not None and self._files is not None:
            meta["objective"] = f"{sol.objective:.6g}"
        if not sol.feasible:
            status = Status.TIMEOUT if sol.stop_reason == "time-limit" else Status.UNSOLVABLE_INCOMPLETELY
            return PlanGenerationResult(status, None, self.name, metrics=meta)
        return PlanGenerationResult(Status.SOLVED_SATISFICING, _plan(sol.plan, lookup), self.name,
                                    metrics=meta)


NOTHING_TO_DO = (
    "hybrid: the goal already holds in the initial state (or there is none), so a symbolic "
    "search has nothing to do and would return the empty plan. If this is a geometric problem "
    "(an objective on the final configuration, such as hybrid's tower), pass its files: "
    "OneshotPlanner(name='hybrid', params={'scene': SCENE.yaml, 'domain': DOMAIN.pddl, "
    "'problem': PROBLEM.pddl}); unified-planning does not read the ';; hybrid:' declarations.")


def _by_name(problem: Any) -> Callable[[str], Any]:
    """Action or object of a unified-planning problem by its (case-insensitive) name."""
    items = {a.name.lower(): a for a in problem.actions}
    items.update({o.name.lower(): o for o in problem.all_objects})

    def get(name: str) -> Any:
        try:
            return items[name.lower()]
        except KeyError:
            from hybrid.errors import InputError

            raise InputError(f"the plan names '{name}', which the unified-planning problem does not "
                             "have: are params domain/problem the files it was read from?",
                             field="problem") from None
    return get


def _plan(texts: list[str], lookup: Callable[[str], Any]) -> Any:
    from unified_planning.plans import ActionInstance, SequentialPlan

    steps = []
    for text in texts:
        name, *args = text.strip("()").split()
        steps.append(ActionInstance(lookup(name), [lookup(a) for a in args]))
    return SequentialPlan(steps)


def register(env: up.environment.Environment | None = None) -> None:
    """Make ``OneshotPlanner(name="hybrid")`` available in ``env`` (default: the global one).

    unified-planning has no plugin entry points, so registration is one explicit call.
    """
    from unified_planning.environment import get_environment

    env = env or get_environment()
    if ENGINE_NAME not in env.factory.engines:
        env.factory.add_engine(ENGINE_NAME, __name__, "HybridPlanner")
