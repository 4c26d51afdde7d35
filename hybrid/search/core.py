"""What every search strategy shares: the problem, the node, the run context, the result.

A strategy searches over *skeletons* (sequences of ground action indices from
the task's initial state). It sees the symbolic task through a small protocol
(``applicable``, ``successor``, ``is_goal``) and geometry only through
``backend.end_state(skeleton)`` (level 1, the paper's section 4.1), whose
``score`` it maximizes. Everything a run counts (expansions, evaluations, cache
hits, time) and every candidate it keeps lives in one :class:`SearchContext`,
so the strategies themselves stay short and cannot disagree on bookkeeping.

Goals, two meanings. Plain PDDL (``goal_terminal``): goal states end the search
branch and the first/cheapest plan to one is the answer. LGP with a symbolic
goal (the tower's ``(handempty)``): a skeleton may *stop* only in a goal state,
but search goes on past it, because a taller tower is further down. Without a
symbolic goal every prefix may stop. A node that may stop is a *candidate*.
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Hashable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hybrid.errors import InputError
from hybrid.lgp.backend import EndStateResult, complete
from hybrid.search.events import (
    Expanded,
    Finished,
    NewBest,
    Observer,
    Pruned,
    Scored,
    SearchEvent,
    Skeleton,
)

if TYPE_CHECKING:
    from hybrid.lgp.backend import Backend

# Why a search stopped (SearchResult.stop_reason).
STOP_GOAL = "goal-found"
STOP_TIME = "time-limit"
STOP_EVALUATIONS = "max-evaluations"
STOP_STAGNATED = "stagnated"  # no better candidate for Limits.patience seconds
STOP_ITERATIONS = "iterations"
STOP_EXPANSIONS = "max-expansions"
STOP_EXHAUSTED = "exhausted"
STOP_DEPTH = "depth-limit"


class SymbolicTask(Protocol):
    """The part of ``hybrid.symbolic.Task`` search uses (states are hashable)."""

    @property
    def init(self) -> Hashable: ...

    has_goal: bool

    def applicable(self, state: Any) -> Sequence[int]: ...

    def successor(self, state: Any, action: int) -> Any: ...

    def is_goal(self, state: Any) -> bool: ...

    def action_name(self, action: int) -> str: ...

    def action_cost(self, action: int) -> float: ...


@dataclass
class Limits:
    """Budgets common to every strategy. ``seed`` feeds ``numpy.random.default_rng``
    (the only randomness a search uses); ``top_k`` candidates are kept for levels 2/3."""

    max_depth: int = 1000
    time_limit: float | None = None
    max_evaluations: int | None = None
    seed: int = 0
    top_k: int = 10
    # seconds without a better candidate after which search stops (None: never): a
    # search that has converged leaves the rest of its share to levels 2/3
    patience: float | None = None

    def __post_init__(self) -> None:
        if self.patience is not None and not self.patience > 0:
            raise InputError(f"patience must be > 0 seconds, got {self.patience}", field="patience")
        if self.max_depth < 0:
            raise InputError(f"max depth must be >= 0, got {self.max_depth}", field="max_depth")
        if self.time_limit is not None and not self.time_limit > 0:
            raise InputError(f"time limit must be > 0 seconds, got {self.time_limit}",
                             field="time_limit")
        if self.max_evaluations is not None and self.max_evaluations < 1:
            raise InputError(f"max evaluations must be >= 1, got {self.max_evaluations}",
                             field="max_evaluations")
        if self.top_k < 1:
            raise InputError(f"top_k must be >= 1, got {self.top_k}", field="top_k")


@dataclass
class SearchProblem:
    """Task + backend + limits + observers: everything a strategy needs, as data.

    ``backend=None`` means :class:`hybrid.lgp.SymbolicBackend` (plain PDDL: a
    goal plan scores minus its cost). A backend written against the three levels
    alone gets the declared abilities' defaults (:func:`hybrid.lgp.backend.complete`).
    ``stop_at_goal`` makes goal states terminal; by default it is on when the
    backend declares itself ``symbolic_only`` (no geometric objective).
    """

    task: SymbolicTask
    backend: Backend = None  # type: ignore[assignment]  # None: SymbolicBackend
    limits: Limits = field(default_factory=Limits)
    stop_at_goal: bool | None = None
    observers: Sequence[Observer] = ()

    def __post_init__(self) -> None:
        if self.backend is None:
            from hybrid.lgp.default import SymbolicBackend

            self.backend = SymbolicBackend(self.task)
        self.backend = complete(self.backend)

    @property
    def goal_terminal(self) -> bool:
        """Plain PDDL: a state that may stop ends its branch (with no goal, or an
        empty one, that is the initial state: the empty plan)."""
        if self.stop_at_goal is not None:
            return bool(self.stop_at_goal)
        return bool(self.backend.symbolic_only)


@dataclass
class Candidate:
    """A skeleton that may stop, with its level-1 result (for levels 2/3 to refine)."""

    skeleton: Skeleton
    end: EndStateResult
    state: Hashable = field(repr=False, compare=False, default=None)
    found_at: int = 0  # evaluation count when found

    @property
    def score(self) -> float:
        return float(self.end.score)


@dataclass
class SearchResult:
    strategy: str
    best_skeleton: Skeleton | None
    best: EndStateResult | None
    candidates: list[Candidate]  # ranked, best first, distinct end states
    expanded: int
    evaluated: int  # backend.end_state calls (cached ones included)
    cache_hits: int
    generated: int  # nodes created
    iterations: int  # MCTS rollouts / best-first pops / beam layers
    time_s: float
    stop_reason: str
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.best_skeleton is not None

    @property
    def best_score(self) -> float | None:
        return None if self.best is None else float(self.best.score)

    def plan(self, task: SymbolicTask) -> list[str]:
        """The best skeleton as PDDL action strings, e.g. ``["(pick b1 table)"]``."""
        return [task.action_name(a) for a in (self.best_skeleton or ())]

    def summary(self) -> dict[str, Any]:
        """The counts a JSON report's ``search`` section holds."""
        return {
            "strategy": self.strategy,
            "stop_reason": self.stop_reason,
            "best_score": self.best_score,
            "plan_length": None if self.best_skeleton is None else len(self.best_skeleton),
            "expanded": self.expanded,
            "evaluated": self.evaluated,
            "cache_hits": self.cache_hits,
            "generated": self.generated,
            "iterations": self.iterations,
            "candidates": len(self.candidates),
            "time_s": self.time_s,
            "options": dict(self.options),
        }


class SearchNode:
    """One node of a search tree, shared by all strategies (after rai's search node).

    Holds the symbolic state, its parent and the action into it (the skeleton
    prefix is rebuilt from parent links: O(depth), only when asked), children
    created on demand by :meth:`transition`, the level-1 result once computed
    and a priority for strategies that order nodes. States are never copied:
    ``task.successor`` builds each once.
    """

    __slots__ = (
        "_actions",
        "_goal",
        "action",
        "children",
        "ctx",
        "depth",
        "end",
        "g",
        "parent",
        "priority",
        "state",
    )

    def __init__(self, ctx: SearchContext, state: Any, parent: SearchNode | None = None,
                 action: int = -1, g: float = 0.0) -> None:
        self.ctx = ctx
        self.state = state
        self.parent = parent
        self.action = action
        self.depth: int = 0 if parent is None else parent.depth + 1
        self.g = g
        self.children: dict[int, SearchNode] = {}
        self.end: EndStateResult | None = None
        self.priority: float = 0.0
        self._actions: tuple[int, ...] | None = None
        self._goal: bool | None = None

    @property
    def skeleton(self) -> Skeleton:
        out: list[int] = []
        n: SearchNode | None = self
        while n is not None and n.parent is not None:
            out.append(n.action)
            n = n.parent
        return tuple(reversed(out))

    @property
    def is_goal(self) -> bool:
        if self._goal is None:
            self._goal = bool(self.ctx.task.is_goal(self.state))
        return self._goal

    @property
    def is_candidate(self) -> bool:
        """May a skeleton stop here? (any node without a goal; goal states otherwise)."""
        return not self.ctx.has_goal or self.is_goal

    @property
    def actions(self) -> tuple[int, ...]:
        """Applicable actions, sorted (so order never depends on hashing), empty at
        the depth limit or at a goal when goals are terminal."""
        if self._actions is None:
            ctx = self.ctx
            if self.depth >= ctx.max_depth or (ctx.goal_terminal and self.is_candidate):
                self._actions = ()
            else:
                self._actions = tuple(sorted(ctx.task.applicable(self.state)))
        return self._actions

    @property
    def is_terminal(self) -> bool:
        """No applicable action, a goal (plain PDDL), or the depth limit."""
        return not self.actions

    is_complete = is_terminal  # rai's name

    def compute(self) -> EndStateResult:
        """Level 1 for this node's end state (asked once, then stored in ``end``)."""
        return self.ctx.evaluate_node(self)

    @property
    def is_feasible(self) -> bool:
        """False once level 1 said the end state is infeasible (unknown counts as feasible)."""
        return self.end is None or bool(self.end.feasible)

    def transition(self, i: int, keep: bool = True) -> SearchNode:
        """The child reached by ``self.actions[i]``. With ``keep`` (tree searches) it
        is stored in ``children`` and reused; open-list searches pass ``keep=False``
        so pruned duplicates are not kept alive by their parent."""
        child = self.children.get(i)
        if child is None:
            a = self.actions[i]
            ctx = self.ctx
            child = type(self)(ctx, ctx.task.successor(self.state, a), self, a,
                               self.g + ctx.action_cost(a))
            if keep:
                self.children[i] = child
            ctx.generated += 1
        return child

    def __repr__(self) -> str:
        return f"{type(self).__name__}(depth={self.depth}, action={self.action}, g={self.g})"


class _TopK:
    """The k best feasible candidates, one per end state, ranked by
    (-score, skeleton length, discovery order): deterministic and O(k) per insert.

    One per end *geometry* where the backend gives a ``shape_key``: relabellings of
    one structure (identical posts exchanged) would otherwise fill the list, and
    levels 2/3 would retry one geometry instead of falling back on another."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.items: list[tuple[tuple[float, int, int], Candidate]] = []
        self.by_id: dict[Hashable, tuple[tuple[float, int, int], Candidate]] = {}

    def offer(self, cand: Candidate, seq: int) -> bool:
        """Insert; True when it became the new best."""
        key = (-cand.score, len(cand.skeleton), seq)
        ident = _identity(cand)
        old = self.by_id.get(ident)
        if old is not None:
            if key >= old[0]:
                return False
            i = bisect.bisect_left(self.items, old[0], key=lambda e: e[0])
            del self.items[i]
            del self.by_id[ident]
        elif len(self.items) >= self.k and key >= self.items[-1][0]:
            return False
        entry = (key, cand)
        i = bisect.bisect_left(self.items, key, key=lambda e: e[0])
        self.items.insert(i, entry)
        self.by_id[ident] = entry
        if len(self.items) > self.k:
            dropped = self.items.pop()
            del self.by_id[_identity(dropped[1])]
        return i == 0

    def ranked(self) -> list[Candidate]:
        return [c for _, c in self.items]


def _identity(cand: Candidate) -> Hashable:
    """What makes two candidates the same for :class:`_TopK`."""
    k = getattr(cand.end, "shape_key", None)
    return cand.state if k is None else ("shape", k)


class SearchContext:
    """One run's mutable bookkeeping: clock, budgets, RNG, counters, candidates, events."""

    def __init__(self, problem: SearchProblem, strategy: str, max_depth: int | None = None) -> None:
        self.problem = problem
        self.strategy = strategy
        self.task = problem.task
        self.backend = problem.backend
        self.limits = problem.limits
        self.observers = tuple(problem.observers)
        self.has_goal = bool(problem.task.has_goal)
        self.goal_terminal = problem.goal_terminal
        self.max_depth = self.limits.max_depth if max_depth is None else max_depth
        self.rng = np.random.default_rng(self.limits.seed)
        self.t0 = time.perf_counter()
        self.deadline = (math.inf if self.limits.time_limit is None
                         else self.t0 + self.limits.time_limit)
        self.max_evaluations = self.limits.max_evaluations or math.inf
        self.expanded = 0
        self.evaluated = 0
        self.cache_hits = 0
        self.generated = 1  # the root
        self.iterations = 0
        self.topk = _TopK(self.limits.top_k)
        self._last_best = self.t0  # when the best candidate last improved
        cost = getattr(self.task, "action_cost", None)
        self._cost = cost if callable(cost) else (lambda a: 1.0)

    # --- small helpers -------------------------------------------------------------
    def action_cost(self, a: int) -> float:
        return float(self._cost(a))

    def root(self, node_type: type[SearchNode] = SearchNode) -> SearchNode:
        return node_type(self, self.task.init)

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def budget_reason(self) -> str | None:
        """Why the run must stop now (time or evaluations), or None. Cheap: call often."""
        if self.evaluated >= self.max_evaluations:
            return STOP_EVALUATIONS
        now = time.perf_counter()
        if now >= self.deadline:
            return STOP_TIME
        p = self.limits.patience
        if p is not None and self.topk.items and now - self._last_best >= p:
            return STOP_STAGNATED
        return None

    def emit(self, event: SearchEvent) -> None:
        for obs in self.observers:
            obs(event)

    @property
    def best(self) -> Candidate | None:
        return self.topk.items[0][1] if self.topk.items else None

    # --- level 1 -------------------------------------------------------------------
    def evaluate(self, skeleton: Skeleton, state: Hashable) -> EndStateResult:
        """Ask level 1 about a candidate skeleton; count it, keep it if good, emit events."""
        res = self.backend.end_state(skeleton)
        self.evaluated += 1
        if res.cached:
            self.cache_hits += 1
        score = float(res.score)
        ok = bool(res.feasible) and math.isfinite(score)
        if self.observers:
            self.emit(Scored(skeleton, score, bool(res.feasible), bool(res.cached), self.evaluated))
        if ok:
            cand = Candidate(skeleton, res, state, self.evaluated)
            if self.topk.offer(cand, self.evaluated):
                self._last_best = time.perf_counter()
                if self.observers:
                    self.emit(NewBest(skeleton, score, self.evaluated))
        return res

    def evaluate_node(self, node: SearchNode) -> EndStateResult:
        if node.end is None:
            node.end = self.evaluate(node.skeleton, node.state)
        return node.end

    # --- the end -------------------------------------------------------------------
    def result(self, stop_reason: str, options: dict[str, Any] | None = None) -> SearchResult:
        best = self.best
        res = SearchResult(
            strategy=self.strategy,
            best_skeleton=None if best is None else best.skeleton,
            best=None if best is None else best.end,
            candidates=self.topk.ranked(),
            expanded=self.expanded,
            evaluated=self.evaluated,
            cache_hits=self.cache_hits,
            generated=self.generated,
            iterations=self.iterations,
            time_s=self.elapsed(),
            stop_reason=stop_reason,
            options=dict(options or {}),
        )
        if self.observers:
            self.emit(Finished(self.strategy, stop_reason, res.expanded, res.evaluated,
                               res.best_score, res.time_s))
        return res


def new_children(ctx: SearchContext, node: SearchNode, seen: set, macro: bool
                 ) -> Iterator[SearchNode]:
    """The not-yet-seen children of ``node``, lazily, in action order.

    With ``macro`` a child that may not stop (the tower: holding a piece) is not
    returned but expanded in place, so its children come instead: search then
    compares stopping points (pick *and* place) by level 1, rather than ranking
    every pick the same. Dead ends among those (holding a board with nowhere to
    put it) are pruned. Stopping the iteration stops the generation.
    """
    observe = bool(ctx.observers)
    stack: list[tuple[SearchNode, int]] = [(node, 0)]
    while stack:
        n, i = stack.pop()
        acts = n.actions
        if i >= len(acts):
            continue
        stack.append((n, i + 1))
        child = n.transition(i, keep=False)
        if child.state in seen:
            if observe:
                ctx.emit(Pruned(child.skeleton, "duplicate"))
            continue
        seen.add(child.state)
        if not macro or child.is_candidate:
            yield child
        elif child.is_terminal:
            if observe:
                ctx.emit(Pruned(child.skeleton, "dead-end"))
        else:
            ctx.expanded += 1
            if observe:
                ctx.emit(Expanded(child.skeleton, len(child.actions), ctx.expanded))
            stack.append((child, 0))


def feasible_score(res: EndStateResult | None) -> float | None:
    """The score when the result is feasible and finite, else None."""
    if res is None or not res.feasible:
        return None
    s = float(res.score)
    return s if math.isfinite(s) else None
