"""The Python API: load a problem, plan, validate. The CLI is a thin layer over it.

::

    import hybrid
    problem = hybrid.load("pddl/tower/domain.pddl", "pddl/tower/tower-12-s0.pddl",
                          scene="geometry/tower-12-s0.yaml")
    solution = hybrid.plan(problem, search="mcts", seed=0, time_limit=30)
    print(solution.plan, solution.objective, solution.feasible)
    report = solution.to_json()

``plan`` runs the method's three levels (paper, section 4): search over
skeletons scored by level 1, then keyframes for the best candidates (pruning
those without feasible keyframes), then the full path for the best one whose
keyframes are feasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from hybrid.errors import InputError
from hybrid.report import LEVELS, Solution

DEFAULT_OBJECTIVE = "tower"
# Share of the time limit given to search when later levels also run: the rest is
# kept for keyframes and path so a time limit bounds the whole run.
SEARCH_SHARE = 0.6


@dataclass
class Problem:
    """A loaded planning problem: the grounded task, its scene and objective (or None
    for plain PDDL), and where they came from."""

    task: Any
    scene: Any = None
    objective: Any = None
    objective_name: str | None = None
    domain: Path | None = None
    problem: Path | None = None
    scene_path: Path | None = None
    objective_options: dict[str, Any] = field(default_factory=dict)

    @property
    def geometric(self) -> bool:
        return self.scene is not None

    def backend(self) -> Any:
        from hybrid.lgp.default import DefaultBackend, SymbolicBackend

        if self.scene is None:
            return SymbolicBackend(self.task)
        return DefaultBackend(self.task, self.scene, self.objective)


def load(domain: str | Path, problem: str | Path, scene: str | Path | None = None,
         objective: str | None = None, objective_options: Mapping[str, Any] | None = None) -> Problem:
    """Parse and ground the PDDL, load and cross-check the scene, build the objective.

    Raises :class:`hybrid.errors.InputError` (with file / line / field) on bad input.
    """
    from hybrid.objectives.registry import default_registry
    from hybrid.symbolic import load_task

    task = load_task(domain, problem)
    sc = obj = None
    name = None
    if scene is not None:
        from hybrid.world import load_scene

        sc = load_scene(scene, task=task)
        name = objective or DEFAULT_OBJECTIVE
        obj = default_registry().create(name, dict(objective_options or {}))
    elif objective is not None:
        raise InputError("an objective needs a scene (--scene FILE): plain PDDL has no geometry",
                         field="objective")
    return Problem(task=task, scene=sc, objective=obj, objective_name=name,
                   domain=Path(domain), problem=Path(problem),
                   scene_path=None if scene is None else Path(scene),
                   objective_options=dict(objective_options or {}))


def _levels_upto(levels: str) -> tuple[str, ...]:
    if levels not in LEVELS:
        raise InputError(f"unknown level '{levels}'; expected one of {', '.join(LEVELS)}",
                         field="levels")
    return LEVELS[: LEVELS.index(levels) + 1]


def plan(problem: Problem, search: str | None = None,
         search_options: Sequence[str] | Mapping[str, Any] | None = None, *,
         seed: int = 0, time_limit: float | None = None, levels: str = "path",
         top_k: int = 5, observers: Sequence[Callable[[Any], None]] = (),
         backend: Any = None, max_depth: int | None = None) -> Solution:
    """Search, then refine the best candidates level by level.

    ``search`` defaults to ``mcts`` with a scene and ``best-first`` for plain PDDL.
    ``time_limit`` bounds the whole run (search gets :data:`SEARCH_SHARE` of it when
    later levels run). The result is never *called* feasible unless every level run
    is feasible by its own strict tolerances.
    """
    from hybrid.search import Limits, SearchProblem, make_strategy

    t0 = time.perf_counter()
    run_levels = _levels_upto(levels) if problem.geometric else ("end",)
    name = search or ("mcts" if problem.geometric else "best-first")
    strategy = make_strategy(name, search_options)
    be = backend if backend is not None else problem.backend()
    search_time = None
    if time_limit is not None:
        if not time_limit > 0:
            raise InputError(f"time limit must be > 0 seconds, got {time_limit}", field="time-limit")
        search_time = time_limit * (SEARCH_SHARE if len(run_levels) > 1 else 0.95)
    limits = Limits(seed=seed, time_limit=search_time, top_k=top_k,
                    **({"max_depth": max_depth} if max_depth is not None else {}))
    sp = SearchProblem(task=problem.task, backend=be, limits=limits,
                       stop_at_goal=not problem.geometric, observers=tuple(observers))
    result = strategy.search(sp)

    sol = Solution(plan=[], skeleton=[], levels_run=run_levels, seed=seed,
                   search=result.summary(), stop_reason=result.stop_reason)
    sol.search["backend"] = be.stats() if hasattr(be, "stats") else {}
    deadline = None if time_limit is None else t0 + time_limit
    chosen = None
    for cand in result.candidates:
        if not cand.end.feasible:
            continue
        if deadline is not None and time.perf_counter() > deadline and chosen is not None:
            break
        entry: dict[str, Any] = {"plan_length": len(cand.skeleton), "score": cand.score}
        kf = pth = None
        if "keyframes" in run_levels:
            kf = be.keyframes(cand.skeleton, cand.end)
            entry["keyframes"] = {"feasible": kf.feasible, "max_eq": kf.max_eq,
                                  "max_ineq": kf.max_ineq, "status": kf.status}
            _emit(observers, {"kind": "solver", "level": "keyframes", "sos": kf.cost,
                              "max_eq": kf.max_eq, "max_ineq": kf.max_ineq})
            if not kf.feasible:
                entry["pruned"] = "keyframes infeasible"
                _emit(observers, {"kind": "pruned", "reason": f"keyframes infeasible ({kf.status})"})
                sol.tried.append(entry)
                if chosen is None:
                    chosen = (cand, kf, None)
                continue
        if "path" in run_levels:
            pth = be.path(cand.skeleton, kf)
            entry["path"] = {"feasible": pth.feasible, "max_eq": pth.max_eq,
                             "max_ineq": pth.max_ineq, "status": pth.status}
            if not pth.feasible:
                entry["pruned"] = "path infeasible"
                sol.tried.append(entry)
                if chosen is None or chosen[1] is None or not chosen[1].feasible:
                    chosen = (cand, kf, pth)
                continue
        sol.tried.append(entry)
        chosen = (cand, kf, pth)
        break
    else:
        if chosen is None and result.candidates:
            c = result.candidates[0]
            chosen = (c, None, None)

    if chosen is not None:
        cand, kf, pth = chosen
        sol.skeleton = list(cand.skeleton)
        sol.plan = [problem.task.action_name(a) for a in cand.skeleton]
        sol.end, sol.keyframes, sol.path = cand.end, kf, pth
    sol.inputs = {
        "domain": str(problem.domain), "problem": str(problem.problem),
        "scene": None if problem.scene_path is None else str(problem.scene_path),
        "objective": problem.objective_name, "objective_options": problem.objective_options,
        "search": name, "search_options": strategy.options_dict(),
        "levels": levels, "time_limit": time_limit, "top_k": top_k,
    }
    sol.time_s = time.perf_counter() - t0
    return sol


def _emit(observers: Sequence[Callable[[Any], None]], event: dict) -> None:
    for ob in observers:
        ob(event)
