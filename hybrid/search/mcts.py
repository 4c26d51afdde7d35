"""MCTS: UCT over action sequences, each rollout scored by level 1 (paper, section 4.3).

Each iteration descends the tree by UCT, adds one child, then unrolls a random
action sequence purely symbolically until no action applies (or a goal, for
plain PDDL, or the depth limit) and asks ``backend.end_state`` about it. The
value backed up is that end state's score.

Where a rollout may stop. A skeleton may stop in a goal state (the tower's
``(handempty)``: not while holding a piece) or, without a symbolic goal,
anywhere. A random rollout's tail can spoil a good prefix (a tower can stop
anywhere), so by default (``prefixes=node``) each iteration scores two stops:
the new tree node (or its deepest ancestor that may stop; stored on the node,
so scored once) and the rollout's last stop, and backs up the better. Every
tree node that may stop thus becomes a candidate, at most two level-1 calls per
rollout. ``prefixes=last`` is the paper's variant (one call per rollout: the
last stop, e.g. the rollout cut back to its last goal state); ``prefixes=all``
scores every stop along the rollout (one call per stop; exact, costly).

Why the defaults are a max backup with c = 0.3, not the paper's UCT (mean,
c = 1.4): the search wants the single best end state, not the best average
branch, and the mean penalizes a branch for its many infeasible rollouts.
Measured on 8 random towers of 17-27 objects, 10 s each, 2 seeds: a median
r - f of 124 against 110, better on all 8 (README); on 8 fresh ones of 12-24
objects (instance seeds 200-207), better on 7 and tied on one; on the 12
instances of 3-6 objects of ``hybrid bench lgp``, the optimum on 12 against 11.
``backup=mean c=1.4`` gives the paper's variant (the bench's paper part runs it).

How long it runs: ``rollouts=auto`` (the default) searches until the time limit
when there is one (and stops earlier only for a reason the report names: the
evaluation limit, the search's patience, an exhausted space), and runs
:data:`DEFAULT_ROLLOUTS` iterations without one. Why not a fixed 100 always: with
``--time-limit 60`` it stopped after 100 iterations, leaving most of the budget
unused without a word; why not unbounded without a time limit: a plain ``hybrid
plan`` (the README's first command) would then run to the 2000 evaluations the API
allows a geometric search, several times longer for the same 6-object tower.

Values are normalized to [0, 1] by the running min and max of the feasible
scores seen (affine, so means stay exact as the range grows); infeasible
rollouts count 0. Memory is bounded by ``node_cap``: at the cap the tree stops
growing and rollouts start from its frontier. A subtree whose every leaf is
terminal and evaluated is *exhausted* and skipped, so a small space is
enumerated exactly once and the search stops with reason ``exhausted``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from hybrid.errors import InputError
from hybrid.search.core import (
    STOP_EXHAUSTED,
    STOP_ITERATIONS,
    SearchContext,
    SearchNode,
    SearchProblem,
    SearchResult,
    feasible_score,
)
from hybrid.search.events import Expanded
from hybrid.search.strategy import Strategy

DEFAULT_ROLLOUTS = 100  # what rollouts=auto means without a time limit


def resolve_rollouts(rollouts: int | str | None, limits: Any) -> int | None:
    """The iteration budget ``rollouts`` stands for under ``limits`` (None: until
    the time or evaluation limit)."""
    if rollouts == "auto":
        return None if limits.time_limit is not None else DEFAULT_ROLLOUTS
    return rollouts  # type: ignore[return-value]


@dataclass
class MCTSOptions:
    rollouts: int | Literal["auto"] | None = field(default="auto", metadata={
        "help": "iterations (one rollout each); auto: until the time limit, or "
                f"{DEFAULT_ROLLOUTS} without one; none: until the time/evaluation limit"})
    c: float = field(default=0.3, metadata={"help": "UCT exploration constant (the paper's UCT: 1.4)"})
    max_depth: int | None = field(default=None, metadata={
        "help": "rollout depth limit (default: the problem's max depth)"})
    node_cap: int = field(default=100_000, metadata={
        "help": "stop growing the tree at this many nodes"})
    normalize: Literal["minmax", "none"] = field(default="minmax", metadata={
        "help": "minmax: scale values to [0,1] by the scores seen; none: raw scores"})
    fail_value: float = field(default=0.0, metadata={
        "help": "value of an infeasible rollout when normalize=none"})
    backup: Literal["mean", "max"] = field(default="max", metadata={
        "help": "node value: max of its rollouts, or their mean (the paper's UCT, with c=1.4)"})
    rollout: Literal["auto", "random", "helpful"] = field(default="auto", metadata={
        "help": "rollout policy: random, or helpful (h_ff's preferred operators, the same "
                "goal heuristic best-first uses; a dead end by h_ff ends the rollout); auto: "
                "helpful on plain PDDL (a goal and no objective), random otherwise"})
    helpful_share: float = field(default=0.9, metadata={
        "help": "helpful rollouts: chance of a helpful action at each step (else any)"})
    prefixes: Literal["node", "last", "all"] = field(default="node", metadata={
        "help": "score the new tree node and the rollout's last stop (node), only the "
                "last stop (last, the paper's), or every stop (all); value: the best"})

    def __post_init__(self) -> None:
        if isinstance(self.rollouts, int) and self.rollouts < 1:
            raise InputError(f"rollouts must be >= 1, got {self.rollouts}", field="rollouts")
        if self.c < 0:
            raise InputError(f"c must be >= 0, got {self.c}", field="c")
        if self.node_cap < 1:
            raise InputError(f"node_cap must be >= 1, got {self.node_cap}", field="node_cap")
        if self.max_depth is not None and self.max_depth < 0:
            raise InputError(f"max_depth must be >= 0, got {self.max_depth}", field="max_depth")
        if not 0.0 <= self.helpful_share <= 1.0:
            raise InputError(f"helpful_share must be in [0, 1], got {self.helpful_share}",
                             field="helpful_share")


class MCTSNode(SearchNode):
    __slots__ = ("best_raw", "exhausted", "n_exhausted", "n_ok", "sum_ok", "untried", "visits")

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.visits = 0
        self.n_ok = 0
        self.sum_ok = 0.0
        self.best_raw = -math.inf
        self.untried: list[int] | None = None  # action positions, in random order
        self.exhausted = False
        self.n_exhausted = 0


class MCTS(Strategy[MCTSOptions]):
    name = "mcts"
    Options = MCTSOptions

    def search(self, problem: SearchProblem) -> SearchResult:
        o: MCTSOptions = self.options
        lim = problem.limits
        rollouts = resolve_rollouts(o.rollouts, lim)
        if rollouts is None and lim.time_limit is None and lim.max_evaluations is None:
            raise InputError("mcts with rollouts=none needs a time limit or max_evaluations",
                             field="rollouts")
        ctx = SearchContext(problem, self.name, o.max_depth)
        run = MCTSRun(ctx, replace(o, rollouts=rollouts))
        return ctx.result(run.loop(), self.options_dict())


class MCTSRun:
    def __init__(self, ctx: SearchContext, o: MCTSOptions) -> None:
        self.ctx = ctx
        self.o = o
        self.lo = math.inf  # running range of feasible scores
        self.hi = -math.inf
        self.root: MCTSNode = ctx.root(MCTSNode)  # type: ignore[assignment]
        self.size = 1
        self._u = ctx.rng.random(0)
        self._k = 0
        self._helpful = self._helpful_policy()

    def _helpful_policy(self) -> Callable[[Any], tuple[float, frozenset[int]]] | None:
        """h_ff with its preferred operators for rollouts, when the options ask for it."""
        mode = self.o.rollout
        if mode == "auto":
            mode = "helpful" if self.ctx.goal_terminal and self.ctx.has_goal else "random"
        if mode == "random":
            return None
        from hybrid.search.heuristics import make_ff_helpful
        from hybrid.symbolic.task import Task

        if not isinstance(self.ctx.task, Task):
            if self.o.rollout == "helpful":
                raise InputError("rollout=helpful needs a grounded PDDL task (h_ff)", field="rollout")
            return None
        return make_ff_helpful(self.ctx.task)

    # --- randomness: one numpy call per 256 draws ------------------------------
    def _uniform(self) -> float:
        if self._k >= len(self._u):
            self._u = self.ctx.rng.random(256)
            self._k = 0
        u = self._u[self._k]
        self._k += 1
        return float(u)

    def _untried(self, node: MCTSNode) -> list[int]:
        if node.untried is None:
            n = len(node.actions)
            node.untried = [int(i) for i in self.ctx.rng.permutation(n)] if n else []
        return node.untried

    # --- the loop --------------------------------------------------------------
    def loop(self) -> str:
        ctx, o = self.ctx, self.o
        # MCTS.search resolved "auto" (resolve_rollouts) before this loop runs
        rollouts: float = math.inf if o.rollouts is None or o.rollouts == "auto" else o.rollouts
        while True:
            if ctx.iterations >= rollouts:
                return STOP_ITERATIONS
            if self.root.exhausted:
                return STOP_EXHAUSTED
            reason = ctx.budget_reason()
            if reason:
                return reason
            leaf = self._select()
            value = self._rollout(leaf)
            ctx.iterations += 1
            self._backup(leaf, value)

    def _select(self) -> MCTSNode:
        node = self.root
        while True:
            if node.is_terminal:
                return node
            untried = self._untried(node)
            if untried:
                if self.size >= self.o.node_cap:
                    return node  # at the cap: roll out from the frontier, grow nothing
                i = untried.pop()
                child: MCTSNode = node.transition(i)  # type: ignore[assignment]
                self.size += 1
                self.ctx.expanded += 1
                if self.ctx.observers:
                    self.ctx.emit(Expanded(child.skeleton, 1, self.ctx.expanded))
                return child
            node = self._best_child(node)

    def _q(self, n: MCTSNode) -> float:
        if n.visits == 0:
            return 0.0
        o = self.o
        if o.normalize == "none":
            if o.backup == "max":
                return n.best_raw if n.n_ok else o.fail_value
            return (n.sum_ok + (n.visits - n.n_ok) * o.fail_value) / n.visits
        span = self.hi - self.lo
        if o.backup == "max":
            if not n.n_ok:
                return 0.0
            return 1.0 if span <= 0 else (n.best_raw - self.lo) / span
        if span <= 0:
            return n.n_ok / n.visits
        return (n.sum_ok - n.n_ok * self.lo) / span / n.visits

    def _best_child(self, node: MCTSNode) -> MCTSNode:
        log_n = math.log(max(node.visits, 1))
        c = self.o.c
        best, best_u = None, -math.inf
        for child in node.children.values():  # insertion order: deterministic
            if child.exhausted:  # type: ignore[attr-defined]
                continue
            u = self._q(child) + c * math.sqrt(log_n / max(child.visits, 1))  # type: ignore[attr-defined,arg-type]
            if u > best_u:
                best, best_u = child, u
        assert best is not None, "a node that is not exhausted has a live child"
        return best  # type: ignore[return-value]

    def _rollout(self, leaf: MCTSNode) -> float | None:
        """Unroll randomly from ``leaf``; score the prefix(es) that may stop; the value."""
        ctx = self.ctx
        task = ctx.task
        has_goal, goal_terminal = ctx.has_goal, ctx.goal_terminal
        mode = self.o.prefixes
        anchor: SearchNode | None = leaf  # deepest tree node on the path that may stop
        while anchor is not None and not anchor.is_candidate:
            anchor = anchor.parent
        skel = list(leaf.skeleton)
        state = leaf.state
        depth = leaf.depth
        later: list[tuple[int, object]] = []  # rollout prefixes that may stop
        if not leaf.is_terminal:
            while depth < ctx.max_depth:
                acts = task.applicable(state)
                if not acts:
                    break
                acts = sorted(acts)
                if self._helpful is not None:
                    h, pref = self._helpful(state)
                    if math.isinf(h):  # a dead end even without deletes: no goal below
                        break
                    good = [x for x in acts if x in pref]
                    if good and self._uniform() < self.o.helpful_share:
                        acts = good
                a = acts[int(self._uniform() * len(acts))]
                state = task.successor(state, a)
                skel.append(a)
                depth += 1
                goal = has_goal and task.is_goal(state)
                if goal or not has_goal:
                    if mode == "all" or not later:
                        later.append((len(skel), state))
                    else:
                        later[-1] = (len(skel), state)  # only the last one is scored
                if goal_terminal and (goal or not has_goal):
                    break
        results = []
        if anchor is not None and (mode != "last" or not later):
            results.append(ctx.evaluate_node(anchor))  # stored on the node: scored once
        for length, st in later:
            if results and ctx.budget_reason():
                break
            results.append(ctx.evaluate(tuple(skel[:length]), st))
        value: float | None = None
        for r in results:
            s = feasible_score(r)
            if s is not None and (value is None or s > value):
                value = s
        return value

    def _backup(self, leaf: MCTSNode, value: float | None) -> None:
        if value is not None:
            self.lo = min(self.lo, value)
            self.hi = max(self.hi, value)
        if leaf.is_terminal and not leaf.exhausted:
            leaf.exhausted = True
            newly = True
        else:
            newly = False
        node: MCTSNode | None = leaf
        while node is not None:
            node.visits += 1
            if value is not None:
                node.n_ok += 1
                node.sum_ok += value
                node.best_raw = max(node.best_raw, value)
            parent: MCTSNode | None = node.parent  # type: ignore[assignment]
            if newly and parent is not None:
                parent.n_exhausted += 1
                untried = parent.untried
                full = untried is not None and not untried
                if full and parent.n_exhausted == len(parent.children):
                    parent.exhausted = True
                else:
                    newly = False
            node = parent
