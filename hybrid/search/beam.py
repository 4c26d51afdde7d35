"""Beam search: keep the ``width`` best nodes of each depth.

Layer by layer, every node of the beam is expanded; children whose state was
seen before are dropped; the rest are ranked by level-1 score (``score``, the
LGP default; a child that may not stop, like the tower's pick, is expanded in
place so a layer is one pick-and-place) or, for
plain PDDL, by a goal heuristic (ties: generation order), and the best
``width`` form the next layer. For plain PDDL the search stops at the first
layer holding a goal; otherwise it runs to the depth limit or until the beam
empties. Incomplete by design: a narrow beam can miss the goal, and then the
result says ``exhausted`` with no plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hybrid.errors import InputError
from hybrid.search.best_first import Heuristic, resolve_heuristic
from hybrid.search.core import (
    STOP_DEPTH,
    STOP_EXHAUSTED,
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


@dataclass
class BeamOptions:
    width: int = field(default=8, metadata={"help": "nodes kept per depth"})
    heuristic: Heuristic = field(default="auto", metadata={
        "help": "score (level 1), ff / add / blind; auto: ff for plain PDDL"})
    max_depth: int | None = field(default=None, metadata={
        "help": "depth limit (default: the problem's max depth)"})
    prune_infeasible: bool = field(default=True, metadata={
        "help": "score mode: drop children whose end state is infeasible"})

    def __post_init__(self) -> None:
        if self.width < 1:
            raise InputError(f"width must be >= 1, got {self.width}", field="width")
        if self.max_depth is not None and self.max_depth < 0:
            raise InputError(f"max_depth must be >= 0, got {self.max_depth}", field="max_depth")


class Beam(Strategy):
    name = "beam"
    Options = BeamOptions

    def search(self, problem: SearchProblem) -> SearchResult:
        o: BeamOptions = self.options
        ctx = SearchContext(problem, self.name, o.max_depth)
        h = resolve_heuristic(o.heuristic, ctx)
        opts = self.options_dict() | {"heuristic": h}
        return ctx.result(self._run(ctx, h), opts)

    def _run(self, ctx: SearchContext, h: str) -> str:
        o: BeamOptions = self.options
        observe = bool(ctx.observers)
        by_score = h == "score"
        hfun = None if by_score else make_heuristic(h, ctx.task)
        root = ctx.root()
        if by_score:
            s0 = feasible_score(ctx.evaluate_node(root)) if root.is_candidate else None
            root.priority = -math.inf if s0 is None else s0
        else:
            if root.is_candidate:
                ctx.evaluate_node(root)
                if ctx.goal_terminal:
                    return STOP_GOAL
            root.priority = -hfun(root.state)  # type: ignore[misc]
        layer = [root]
        seen = {root.state}
        while True:
            reason = ctx.budget_reason()
            if reason:
                return reason
            if all(n.is_terminal for n in layer):
                at_limit = any(n.depth >= ctx.max_depth for n in layer)
                return STOP_DEPTH if at_limit else STOP_EXHAUSTED
            ctx.iterations += 1
            children: list[SearchNode] = []
            goals: list[SearchNode] = []
            stop: str | None = None
            for node in layer:
                if stop:
                    break
                ctx.expanded += 1
                if observe:
                    ctx.emit(Expanded(node.skeleton, len(node.actions), ctx.expanded))
                for child in new_children(ctx, node, seen, macro=by_score):
                    if by_score:
                        s = feasible_score(ctx.evaluate_node(child))
                        if s is None and o.prune_infeasible:
                            if observe:
                                ctx.emit(Pruned(child.skeleton, "infeasible"))
                        else:
                            child.priority = -math.inf if s is None else s
                            children.append(child)
                    else:
                        hc = hfun(child.state)  # type: ignore[misc]
                        if math.isinf(hc):
                            if observe:
                                ctx.emit(Pruned(child.skeleton, "dead-end"))
                        else:
                            child.priority = -hc
                            children.append(child)
                            if child.is_candidate:
                                goals.append(child)
                    stop = ctx.budget_reason()  # level 1 can be slow: check per child
                    if stop:
                        break
            if goals:
                for g in goals:  # every goal of this depth is a candidate plan
                    if ctx.evaluated >= ctx.max_evaluations:
                        break
                    ctx.evaluate_node(g)
                if ctx.goal_terminal and any(g.end is not None for g in goals):
                    return STOP_GOAL
            if stop:
                return stop
            # stable sort: equal priorities keep generation order
            children.sort(key=lambda n: -n.priority)
            if observe:
                for n in children[o.width:]:
                    ctx.emit(Pruned(n.skeleton, "beam"))
            layer = children[: o.width]
            if not layer:
                return STOP_EXHAUSTED
