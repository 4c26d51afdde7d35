"""The default geometric backend (levels 1-3 on our KOMO) and the symbolic-only one.

Level 1 depends only on the symbolic end state's kinematic structure, so
``end_state`` rolls the skeleton through the task, takes
``task.kinematics(final_state)`` and caches the result by
``structure.key()``: two skeletons that reach the same structure (posts placed
in another order) cost one optimization. Levels 2 and 3 are KOMO problems
over the whole skeleton; they are built by :mod:`hybrid.komo` and called here
through ``keyframes_fn`` / ``path_fn`` (resolved from ``hybrid.motion.skeleton``
when not given).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hybrid.lgp.backend import BackendBase, EndStateResult, KeyframesResult, PathResult
from hybrid.lgp.level1.solve import Level1Options, solve_end_state

if TYPE_CHECKING:
    from hybrid.objectives.base import Objective
    from hybrid.symbolic.task import Task
    from hybrid.world.scene import Scene


def rollout_state(task: Task, skeleton: Sequence[int]):
    """The symbolic state after applying ``skeleton`` from ``task.init``; raises
    ValueError on an inapplicable action (a search bug, not user input)."""
    s = task.init
    for k, a in enumerate(skeleton):
        if hasattr(task, "is_applicable") and not task.is_applicable(s, a):
            raise ValueError(f"action {k} ({task.action_name(a)}) is not applicable")
        s = task.successor(s, a)
    return s


def _komo_level(name: str) -> Callable[..., Any]:
    try:
        from hybrid.motion import skeleton as mod  # type: ignore[attr-defined]
    except ImportError as exc:
        raise NotImplementedError(
            f"level '{name}' needs hybrid.motion.skeleton.{name}(...), which is not available: {exc}"
        ) from None
    fn = getattr(mod, name, None)
    if fn is None:
        raise NotImplementedError(f"hybrid.motion.skeleton has no '{name}' function")
    return fn


def shape_classes(geometry: Any, task: Task | None = None) -> dict[str, tuple]:
    """Movable objects by what makes them interchangeable in an end geometry: shape,
    extents and PDDL type (fixed objects, such as tables, are only themselves).
    :meth:`hybrid.symbolic.kinematics.KinematicStructure.shape_key` reads these."""
    g = getattr(task, "grounding", None)
    types = dict(zip(g.objects, g.obj_type)) if g is not None else {}
    return {name: ("body", b.shape, round(b.hx, 9), round(b.hy, 9), round(b.height, 9), types.get(name))
            for name, b in geometry.items() if not b.fixed}


class DefaultBackend(BackendBase):
    """Levels 1-3: end state (cached), keyframes, path."""

    name = "default"

    def __init__(self, task: Task, scene: Scene, objective: Objective,
                 level1: Level1Options | None = None,
                 keyframes_fn: Callable[..., KeyframesResult] | None = None,
                 path_fn: Callable[..., PathResult] | None = None,
                 geometry: Any = None, action_cost_weight: float = 1e-3,
                 cache_size: int = 20_000):
        """``action_cost_weight`` per unit of plan cost is subtracted from the
        level-1 score (the paper's control costs, in their simplest form): it only
        breaks near-ties, so among skeletons reaching the same end structure the
        shortest wins instead of one padded with useless pick-and-place pairs."""
        from hybrid.lgp.level1.geometry import geometry_from_scene

        self.task, self.scene, self.objective = task, scene, objective
        self.geometry = geometry if geometry is not None else geometry_from_scene(scene)
        self.level1 = level1 or Level1Options()
        self.action_cost_weight = float(action_cost_weight)
        self.cache_size = int(cache_size)  # level-1 results kept (~9 KB each)
        self._keyframes_fn, self._path_fn = keyframes_fn, path_fn
        self._cache: dict[tuple, EndStateResult] = {}
        self._classes = shape_classes(self.geometry, task)
        self._stats = {"end_state_calls": 0, "end_state_solves": 0, "cache_hits": 0,
                       "end_state_time_s": 0.0, "keyframes_calls": 0, "keyframes_time_s": 0.0,
                       "path_calls": 0, "path_time_s": 0.0}

    def structure(self, skeleton: Sequence[int]):
        return self.task.kinematics(rollout_state(self.task, skeleton))

    def cache_key(self, skeleton: Sequence[int]) -> tuple:
        """Level 1 depends only on the end state's kinematic structure."""
        return self.structure(skeleton).key()

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:
        return self.charge(self.structure_result(skeleton), skeleton)

    def structure_result(self, skeleton: Sequence[int]) -> EndStateResult:
        """Level 1 of the skeleton's end structure, cached by it; no action cost."""
        t0 = time.perf_counter()
        self._stats["end_state_calls"] += 1
        ks = self.structure(skeleton)
        key = ks.key()
        hit = self._cache.get(key)
        if hit is not None:
            self._stats["cache_hits"] += 1
            self._stats["end_state_time_s"] += time.perf_counter() - t0
            return replace(hit, cached=True)
        res = solve_end_state(ks, self.geometry, self.objective, self.level1)
        res.shape_key = ks.shape_key(self._classes)
        self._cache[key] = res
        if len(self._cache) > self.cache_size:  # bounded memory on long runs: drop the oldest
            del self._cache[next(iter(self._cache))]
        self._stats["end_state_solves"] += 1
        self._stats["end_state_time_s"] += time.perf_counter() - t0
        return res

    def charge(self, res: EndStateResult, skeleton: Sequence[int]) -> EndStateResult:
        """The structure's result, minus this skeleton's action cost."""
        if not self.action_cost_weight:
            return res
        cost_fn = getattr(self.task, "action_cost", None)
        cost = float(sum(cost_fn(a) for a in skeleton)) if cost_fn else float(len(skeleton))
        pen = self.action_cost_weight * cost
        return replace(res, score=res.score - pen, terms={**res.terms, "action_cost": pen})

    def build_order(self, skeleton: Sequence[int], end: EndStateResult) -> tuple[int, ...]:
        """The skeleton that levels 2/3 should run: the same end state, its placements
        bottom-up (:func:`hybrid.lgp.order.bottom_up`; unchanged when it cannot be
        reordered). :class:`BackendBase`'s default keeps the order as found."""
        from hybrid.lgp.order import bottom_up

        return bottom_up(self.task, skeleton, end.poses)

    def keyframes(self, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
        fn = self._keyframes_fn or _komo_level("keyframes")
        t0 = time.perf_counter()
        res = fn(self.task, self.scene, list(skeleton), end)
        self._stats["keyframes_calls"] += 1
        self._stats["keyframes_time_s"] += time.perf_counter() - t0
        return res

    def path(self, skeleton: Sequence[int], keyframes: KeyframesResult) -> PathResult:
        fn = self._path_fn or _komo_level("path")
        t0 = time.perf_counter()
        res = fn(self.task, self.scene, list(skeleton), keyframes)
        self._stats["path_calls"] += 1
        self._stats["path_time_s"] += time.perf_counter() - t0
        return res

    def stats(self) -> dict[str, Any]:
        return dict(self._stats, cache_size=len(self._cache))


class SymbolicBackend(BackendBase):
    """Plain PDDL with no scene: every skeleton is geometrically feasible.

    ``end_state`` scores a skeleton by plan cost: ``-cost`` when it reaches the
    symbolic goal, else ``-cost - goal_penalty * (unmet goal literals)`` (counted
    from the grounding's goal atoms, or ``task.goal_distance`` when the task has
    one; ``-inf`` when neither is available) so a search still prefers
    prefixes that get closer to the goal; the result is
    "feasible" either way (geometry never objects), and ``terms['goal']`` says
    whether the goal holds. Keyframes and path are trivially feasible and empty.
    """

    name = "symbolic"
    symbolic_only = True  # no geometric objective: a goal state ends its search branch

    def __init__(self, task: Task, goal_penalty: float = 1e4):  # > any plan cost: goals first
        self.task = task
        self.goal_penalty = goal_penalty
        self._stats = {"end_state_calls": 0}

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:
        t0 = time.perf_counter()
        self._stats["end_state_calls"] += 1
        s = rollout_state(self.task, skeleton)
        cost_fn = getattr(self.task, "action_cost", None)
        cost = float(sum(cost_fn(a) for a in skeleton)) if cost_fn else float(len(skeleton))
        goal = bool(self.task.is_goal(s))
        if goal:
            score = -cost
        else:
            unmet = self.unmet_goals(s)
            score = -cost - self.goal_penalty * unmet if unmet is not None else float("-inf")
        return EndStateResult(feasible=True, cost=cost, score=score, reward=0.0,
                              time_s=time.perf_counter() - t0, status="goal" if goal else "no-goal",
                              terms={"goal": float(goal), "plan_cost": cost})

    def unmet_goals(self, state: Any) -> float | None:
        """Goal literals that do not hold in ``state`` (None if not countable)."""
        dist = getattr(self.task, "goal_distance", None)
        if dist is not None:
            return float(dist(state))
        g = getattr(self.task, "grounding", None)
        pos, neg = getattr(g, "goal_pos", None), getattr(g, "goal_neg", None)
        if pos is None or neg is None or not hasattr(self.task, "bits"):
            return None
        b = self.task.bits(state)
        pos, neg = np.asarray(pos, int), np.asarray(neg, int)
        return float((~b[pos]).sum() + b[neg].sum())

    def keyframes(self, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
        return KeyframesResult(feasible=True, cost=0.0, q=np.zeros((0, 0)), status="symbolic")

    def path(self, skeleton: Sequence[int], keyframes: KeyframesResult) -> PathResult:
        return PathResult(feasible=True, cost=0.0, q=np.zeros((0, 0)), status="symbolic")

    def stats(self) -> dict[str, Any]:
        return dict(self._stats)
