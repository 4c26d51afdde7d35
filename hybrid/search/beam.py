"""Beam search: keep the ``width`` best nodes of each depth, widening while time is left.

Layer by layer, every node of the beam is expanded; children whose state was
seen before are dropped; the rest are ranked by level-1 score (``score``, the
LGP default; a child that may not stop, like the tower's pick, is expanded in
place so a layer is one pick-and-place) or, for plain PDDL, by a goal
heuristic (ties: generation order), and the best ``width`` form the next
layer. For plain PDDL a pass stops at the first layer holding a goal;
otherwise it runs to the depth limit or until the beam empties.

A pass is incomplete by design (a narrow beam can miss the optimum or the
goal). With ``widen`` and a budget to stop it (a time limit or a maximum of
evaluations), a pass that dropped nodes for width is followed by one twice as
wide, until the budget is spent, a goal is found (plain PDDL) or a pass drops
nothing (then the reachable space was enumerated: ``exhausted``). Level-1
results are remembered by end state across passes, so a wider pass pays only
for states the narrower one never reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from hybrid.errors import InputError
from hybrid.lgp.backend import EndStateResult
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
    width: int = field(default=8, metadata={"help": "nodes kept per depth (first pass)"})
    heuristic: Heuristic = field(default="auto", metadata={
        "help": "score (level 1), ff / add / blind; auto: ff for plain PDDL"})
    max_depth: int | None = field(default=None, metadata={
        "help": "depth limit (default: the problem's max depth)"})
    prune_infeasible: bool = field(default=True, metadata={
        "help": "score mode: drop children whose end state is infeasible"})
    widen: bool = field(default=True, metadata={
        "help": "with a time or evaluation limit: rerun twice as wide while nodes were dropped"})

    def __post_init__(self) -> None:
        if self.width < 1:
            raise InputError(f"width must be >= 1, got {self.width}", field="width")
        if self.max_depth is not None and self.max_depth < 0:
            raise InputError(f"max_depth must be >= 0, got {self.max_depth}", field="max_depth")


class Beam(Strategy[BeamOptions]):
    name = "beam"
    Options = BeamOptions
    # measured on 11 unseen towers at 60 s: with a 10 s patience beam stopped before a
    # widening pass that later found a taller tower on 4 of them (best-first: identical)
    patient = False

    def search(self, problem: SearchProblem) -> SearchResult:
        o: BeamOptions = self.options
        ctx = SearchContext(problem, self.name, o.max_depth)
        h = resolve_heuristic(o.heuristic, ctx)
        hfun = None if h == "score" else make_heuristic(h, ctx.task)
        budgeted = ctx.limits.time_limit is not None or ctx.limits.max_evaluations is not None
        memo: dict[Any, EndStateResult] = {}
        width, passes = o.width, 0
        while True:
            passes += 1
            reason, dropped = self._pass(ctx, hfun, width, memo)
            if reason not in (STOP_DEPTH, STOP_EXHAUSTED) or not dropped:
                break
            if not (o.widen and budgeted) or ctx.budget_reason():
                break
            width *= 2
        opts = self.options_dict() | {"heuristic": h, "passes": passes, "last_width": width}
        return ctx.result(reason, opts)

    def _evaluate(self, ctx: SearchContext, node: SearchNode,
                  memo: dict[Any, EndStateResult]) -> EndStateResult:
        """Level 1 once per end state over all passes (it depends on nothing else)."""
        if node.end is None:
            hit = memo.get(node.state)
            if hit is None:
                hit = memo[node.state] = ctx.evaluate(node.skeleton, node.state)
            node.end = hit
        return node.end

    def _pass(self, ctx: SearchContext, hfun: Any, width: int,
              memo: dict[Any, EndStateResult]) -> tuple[str, bool]:
        """One beam pass; (why it stopped, whether any node was dropped for width)."""
        o: BeamOptions = self.options
        observe = bool(ctx.observers)
        by_score = hfun is None
        dropped = False
        root = ctx.root()
        if by_score:
            s0 = feasible_score(self._evaluate(ctx, root, memo)) if root.is_candidate else None
            root.priority = -math.inf if s0 is None else s0
        else:
            if root.is_candidate:
                self._evaluate(ctx, root, memo)
                if ctx.goal_terminal:
                    return STOP_GOAL, dropped
            root.priority = -hfun(root.state)
        layer = [root]
        seen = {root.state}
        while True:
            reason = ctx.budget_reason()
            if reason:
                return reason, dropped
            if all(n.is_terminal for n in layer):
                at_limit = any(n.depth >= ctx.max_depth for n in layer)
                return (STOP_DEPTH if at_limit else STOP_EXHAUSTED), dropped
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
                        s = feasible_score(self._evaluate(ctx, child, memo))
                        if s is None and o.prune_infeasible:
                            if observe:
                                ctx.emit(Pruned(child.skeleton, "infeasible"))
                        else:
                            child.priority = -math.inf if s is None else s
                            children.append(child)
                    else:
                        hc = hfun(child.state)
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
                    self._evaluate(ctx, g, memo)
                if ctx.goal_terminal and any(g.end is not None for g in goals):
                    return STOP_GOAL, dropped
            if stop:
                return stop, dropped
            # stable sort: equal priorities keep generation order
            children.sort(key=lambda n: -n.priority)
            if len(children) > width:
                dropped = True
                if observe:
                    for n in children[width:]:
                        ctx.emit(Pruned(n.skeleton, "beam"))
            layer = children[:width]
            if not layer:
                return STOP_EXHAUSTED, dropped
