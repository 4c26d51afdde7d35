"""Best-first search: by level-1 score, or by a goal heuristic for plain PDDL.

Two priorities, one open list:

- ``heuristic=score`` (the LGP default): a node's priority is the level-1
  score of its end state, computed when the node is generated, highest first.
  A node that may not stop there (the tower, holding a piece) is expanded in
  place (:func:`hybrid.search.core.new_children`), so a pick and the place
  after it are one step and every stopping point is ranked by its own score.
  States are expanded once: level 1 depends only on the end state.
- ``heuristic=ff|add|blind`` (the default when goals are terminal, i.e. plain
  PDDL): greedy best-first on h (ties: lower g) or, with ``greedy=false``,
  weighted A* on g + weight * h with re-opening. Dead ends (h = inf) are pruned.
  The goal test is made when a node is popped, so weighted A* keeps its bound.

Ties always fall back to insertion order: runs are deterministic.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, cast

from hybrid.errors import InputError
from hybrid.search.core import (
    STOP_EXHAUSTED,
    STOP_EXPANSIONS,
    STOP_GOAL,
    SearchContext,
    SearchNode,
    SearchProblem,
    SearchResult,
    feasible_score,
    new_children,
)
from hybrid.search.events import Expanded, Pruned
from hybrid.search.heuristics import make_heuristic
from hybrid.search.strategy import Strategy
from hybrid.symbolic.task import Task

Heuristic = Literal["auto", "score", "ff", "add", "blind"]


def resolve_heuristic(name: str, ctx: SearchContext) -> str:
    if name != "auto":
        return name
    return "ff" if ctx.goal_terminal else "score"


@dataclass
class BestFirstOptions:
    heuristic: Heuristic = field(default="auto", metadata={
        "help": "score (level 1), ff / add / blind (goal distance); auto: ff for plain PDDL"})
    greedy: bool = field(default=True, metadata={
        "help": "goal heuristics: order by h alone (greedy) or by g + weight*h (A*)"})
    weight: float = field(default=1.0, metadata={"help": "weight of h in weighted A*"})
    max_expansions: int = field(default=1_000_000, metadata={"help": "expansion budget"})
    lazy: bool = field(default=False, metadata={
        "help": "goal heuristics: compute h when a node is popped, not when generated "
                "(children queue with their parent's h: far fewer h calls on wide tasks)"})
    preferred: bool = field(default=True, metadata={
        "help": "heuristic=ff, greedy: Fast Downward's lazy greedy search with preferred "
                "operators (h_ff's helpful actions get their own queue, boosted on progress); "
                "false: the plain open list"})
    landmarks: bool = field(default=True, metadata={
        "help": "preferred: add LAMA's landmark-count heuristic (its own open lists and "
                "preferred operators) beside h_ff"})
    landmark_preferred: bool = field(default=False, metadata={
        "help": "landmarks: also prefer the actions that add a future landmark whose "
                "greedy-necessary predecessors are past (lama-first does not: pref=false)"})
    h_costs: Literal["unit", "real"] = field(default="unit", metadata={
        "help": "preferred: what h_ff counts on a task with action costs: unit (actions, as "
                "Fast Downward's lama-first: far fewer states on elevators and transport, plans "
                "a little dearer) or real (their costs)"})
    boost: int = field(default=1000, metadata={
        "help": "preferred: pops from the preferred queue granted when h improves"})
    goals: int = field(default=1, metadata={
        "help": "plain PDDL: goal plans to collect before stopping"})
    prune_infeasible: bool = field(default=True, metadata={
        "help": "score mode: do not expand nodes whose end state is infeasible"})

    def __post_init__(self) -> None:
        if self.weight < 0:
            raise InputError(f"weight must be >= 0, got {self.weight}", field="weight")
        if self.max_expansions < 1:
            raise InputError(f"max_expansions must be >= 1, got {self.max_expansions}",
                             field="max_expansions")
        if self.boost < 0:
            raise InputError(f"boost must be >= 0, got {self.boost}", field="boost")
        if self.h_costs not in ("unit", "real"):
            raise InputError(f"h_costs must be unit or real, got {self.h_costs!r}", field="h_costs")
        if self.goals < 1:
            raise InputError(f"goals must be >= 1, got {self.goals}", field="goals")


class BestFirst(Strategy[BestFirstOptions]):
    name = "best-first"
    Options = BestFirstOptions

    def search(self, problem: SearchProblem) -> SearchResult:
        ctx = SearchContext(problem, self.name)
        h = resolve_heuristic(self.options.heuristic, ctx)
        opts = self.options_dict() | {"heuristic": h}
        if h == "score":
            return ctx.result(self._by_score(ctx), opts)
        if h == "ff" and self.options.greedy and self.options.preferred and self.options.goals == 1 \
                and ctx.goal_terminal and isinstance(ctx.task, Task):
            from hybrid.search.heuristics import make_ff_helpful

            lmc = None
            if self.options.landmarks:
                from hybrid.symbolic.landmarks import LandmarkCount

                lmc = LandmarkCount(ctx.task)
            hpref = make_ff_helpful(ctx.task, unit=self.options.h_costs == "unit")
            return ctx.result(self._lazy_preferred(ctx, hpref, lmc),
                              opts | {"lazy": True})
        return ctx.result(self._by_heuristic(ctx, make_heuristic(h, ctx.task)), opts)

    # --- goal heuristic ------------------------------------------------------------
    def _by_heuristic(self, ctx: SearchContext, hfun: Any) -> str:
        o: BestFirstOptions = self.options
        greedy, w = o.greedy, o.weight
        observe = bool(ctx.observers)
        root = ctx.root()
        h0 = hfun(root.state)
        if math.isinf(h0):
            if observe:
                ctx.emit(Pruned((), "dead-end"))
            return STOP_EXHAUSTED
        root.priority = h0
        lazy = o.lazy
        counter = 0
        heap: list[tuple[float, float, int, SearchNode]] = [
            (h0 if greedy else w * h0, 0.0 if greedy else h0, counter, root)]
        best_g: dict[Any, float] = {root.state: 0.0}
        goals = 0
        while heap:
            reason = ctx.budget_reason()
            if reason:
                return reason
            if ctx.expanded >= o.max_expansions:
                return STOP_EXPANSIONS
            _, _, _, node = heapq.heappop(heap)
            if node.g > best_g.get(node.state, math.inf):
                continue  # a cheaper path to this state was found after this push
            ctx.iterations += 1
            if node.is_candidate:
                ctx.evaluate_node(node)
                if ctx.goal_terminal:
                    goals += 1
                    if goals >= o.goals:
                        return STOP_GOAL
                    continue
            if lazy and node.parent is not None:
                node.priority = hfun(node.state)
                if math.isinf(node.priority):
                    if observe:
                        ctx.emit(Pruned(node.skeleton, "dead-end"))
                    best_g[node.state] = -math.inf
                    continue
            hp = node.priority
            actions = node.actions
            for i in range(len(actions)):
                if ctx.budget_reason():
                    break  # h can cost milliseconds on big tasks; the loop's top says why
                child = node.transition(i, keep=False)
                old = best_g.get(child.state)
                if old is not None and (greedy or old <= child.g):
                    if observe:
                        ctx.emit(Pruned(child.skeleton, "duplicate"))
                    continue
                if lazy:
                    hc = hp  # its own h is computed when it is popped
                else:
                    hc = hfun(child.state)
                    if math.isinf(hc):
                        if observe:
                            ctx.emit(Pruned(child.skeleton, "dead-end"))
                        best_g[child.state] = -math.inf  # never again
                        continue
                    child.priority = hc
                best_g[child.state] = child.g
                counter += 1
                if greedy:
                    heapq.heappush(heap, (hc, child.g, counter, child))
                else:
                    heapq.heappush(heap, (child.g + w * hc, hc, counter, child))
            ctx.expanded += 1
            if observe:
                ctx.emit(Expanded(node.skeleton, len(actions), ctx.expanded))
        return STOP_EXHAUSTED

    # --- lazy greedy with preferred operators (Fast Downward's lazy_greedy) ----------
    def _lazy_preferred(self, ctx: SearchContext, hpref: Any, lmc: Any = None) -> str:
        """Deferred evaluation: a successor enters the open lists with its parent's h
        and is generated and evaluated only when popped, so a wide node costs one h
        call, not one per child. Successors by preferred operators (h_ff's helpful
        actions; with ``landmark_preferred``, also those adding a landmark that is due) also enter
        a preferred-only list per heuristic. Lists are chosen as Fast Downward's
        alternation does (the least used first), and each improvement of a
        heuristic's best value grants the preferred lists ``boost`` pops. With
        ``lmc`` (landmarks) this is LAMA's first iteration: lists for h_ff and
        lmcount. Ties: first in, first out."""
        import numpy as np

        o: BestFirstOptions = self.options
        observe = bool(ctx.observers)
        task = cast(Task, ctx.task)  # search() chose this path for a grounded Task only
        root = ctx.root()
        if root.is_candidate:
            ctx.evaluate_node(root)
            return STOP_GOAL
        nh = 2 if lmc is not None else 1
        # one list per heuristic, then one preferred-only list per heuristic, in
        # Fast Downward's order: on equal priority the first wins, so the order
        # decides ties (it halved parking's states against [ff, ff-pref, lm, lm-pref])
        lists: list[list[tuple[float, int, SearchNode, Sequence[int], int]]] = [
            [] for _ in range(2 * nh)]
        prio = [0] * len(lists)
        best = [math.inf] * nh
        status_of: dict[SearchNode, Any] = {}
        counter = 0

        def evaluate(node: SearchNode, parent_status: Any) -> tuple[list[float], set[int]] | None:
            h, pref = hpref(node.state)
            if math.isinf(h):
                return None
            hs = [h]
            pset = set(pref)
            if lmc is not None:
                b = task.bits(node.state)
                status = lmc.progress(parent_status, b)
                status_of[node] = status
                hs.append(lmc.value(status, b))
                acts = node.actions
                if acts and o.landmark_preferred:
                    pset.update(lmc.preferred(status, np.asarray(acts, dtype=np.int64)).tolist())
            improved = False
            for k in range(nh):
                if hs[k] < best[k]:
                    best[k] = hs[k]
                    improved = True
            if improved:
                for k in range(nh):
                    prio[nh + k] -= o.boost
            return hs, pset

        def expand(node: SearchNode, hs: list[float], pref: set[int]) -> None:
            # one entry per node and list, (h, counter, node, indices, position), moved
            # to the next index when popped: a node's successors are consecutive in
            # each list anyway (same h, consecutive insertion), so this is the order
            # of one entry per successor, without pushing the many never popped
            nonlocal counter
            acts = node.actions
            counter += 1
            every = range(len(acts))
            chosen = [i for i, a in enumerate(acts) if a in pref] if pref else []
            for k in range(nh):
                if len(every):
                    heapq.heappush(lists[k], (hs[k], counter, node, every, 0))
                if chosen:
                    heapq.heappush(lists[nh + k], (hs[k], counter, node, chosen, 0))
            ctx.expanded += 1
            if observe:
                ctx.emit(Expanded(node.skeleton, len(acts), ctx.expanded))

        r = evaluate(root, None)
        if r is None:
            if observe:
                ctx.emit(Pruned((), "dead-end"))
            return STOP_EXHAUSTED
        root.priority = r[0][0]
        seen: set[Any] = {root.state}
        expand(root, *r)
        while True:
            reason = ctx.budget_reason()
            if reason:
                return reason
            if ctx.expanded >= o.max_expansions:
                return STOP_EXPANSIONS
            k = -1
            for j, q in enumerate(lists):
                if q and (k < 0 or prio[j] < prio[k]):
                    k = j
            if k < 0:
                return STOP_EXHAUSTED
            prio[k] += 1
            q = lists[k]
            hk, cnt, parent, idxs, pos = q[0]
            if pos + 1 < len(idxs):
                heapq.heapreplace(q, (hk, cnt, parent, idxs, pos + 1))
            else:
                heapq.heappop(q)
            a = parent.actions[idxs[pos]]
            state = task.successor(parent.state, a)
            if state in seen:
                continue
            seen.add(state)
            child = SearchNode(ctx, state, parent, a, parent.g + ctx.action_cost(a))
            ctx.generated += 1
            ctx.iterations += 1
            if child.is_candidate:
                ctx.evaluate_node(child)
                return STOP_GOAL
            r = evaluate(child, status_of.get(parent))
            if r is None:
                if observe:
                    ctx.emit(Pruned(child.skeleton, "dead-end"))
                continue
            child.priority = r[0][0]
            expand(child, *r)

    # --- level-1 score -------------------------------------------------------------
    def _by_score(self, ctx: SearchContext) -> str:
        o: BestFirstOptions = self.options
        observe = bool(ctx.observers)
        root = ctx.root()
        p0 = self._score(ctx, root, -math.inf)
        if p0 is None:  # the root's own end state is infeasible: nothing to search from
            return STOP_EXHAUSTED
        root.priority = p0
        counter = 0
        heap: list[tuple[float, int, int, SearchNode]] = [(-root.priority, 0, counter, root)]
        seen = {root.state}
        while heap:
            reason = ctx.budget_reason()
            if reason:
                return reason
            if ctx.expanded >= o.max_expansions:
                return STOP_EXPANSIONS
            _, _, _, node = heapq.heappop(heap)
            ctx.iterations += 1
            ctx.expanded += 1
            if observe:
                ctx.emit(Expanded(node.skeleton, len(node.actions), ctx.expanded))
            for child in new_children(ctx, node, seen, macro=True):
                p = self._score(ctx, child, node.priority)
                if p is not None:
                    child.priority = p
                    counter += 1
                    heapq.heappush(heap, (-p, -child.depth, counter, child))
                if ctx.budget_reason():
                    break  # level 1 can be slow: check per child; the loop's top says why
        return STOP_EXHAUSTED

    def _score(self, ctx: SearchContext, node: SearchNode, inherited: float) -> float | None:
        """Priority of a new node; None when it is pruned as infeasible."""
        if not node.is_candidate:
            return inherited
        s = feasible_score(ctx.evaluate_node(node))
        if s is None:
            if self.options.prune_infeasible and node.parent is not None:
                if ctx.observers:
                    ctx.emit(Pruned(node.skeleton, "infeasible"))
                return None
            return -math.inf
        return s
