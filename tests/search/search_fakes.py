"""Stand-ins for a symbolic task and a level-1 backend with a known optimum.

``TreeTask``'s state is the skeleton itself, so every action sequence is its own
end state and the fake backend may score sequences freely; the optimum is then
found by brute-force enumeration in the tests, never hard-coded.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np

from hybrid.lgp.backend import EndStateResult

Skel = tuple[int, ...]


class TreeTask:
    """``branching`` actions at every state until ``depth``; ``forbid(state, a)`` removes some."""

    def __init__(self, branching: int, depth: int, goal: Callable[[Skel], bool] | None = None,
                 forbid: Callable[[Skel, int], bool] | None = None) -> None:
        self.branching = branching
        self.depth = depth
        self.goal = goal
        self.forbid = forbid
        self.init: Skel = ()
        self.has_goal = goal is not None
        self.successor_calls = 0

    def applicable(self, state: Skel) -> list[int]:
        if len(state) >= self.depth:
            return []
        acts = range(self.branching)
        return [a for a in acts if not (self.forbid and self.forbid(state, a))]

    def successor(self, state: Skel, a: int) -> Skel:
        self.successor_calls += 1
        return state + (a,)

    def is_goal(self, state: Skel) -> bool:
        return True if self.goal is None else bool(self.goal(state))

    def action_name(self, a: int) -> str:
        return f"(act a{a})"

    def action_cost(self, a: int) -> float:
        return 1.0

    def all_states(self) -> list[Skel]:
        out: list[Skel] = [()]
        frontier: list[Skel] = [()]
        while frontier:
            nxt = []
            for s in frontier:
                for a in self.applicable(s):
                    nxt.append(self.successor(s, a))
            out.extend(nxt)
            frontier = nxt
        return out


class ScoreBackend:
    """Deterministic level 1: ``score(skeleton)``; caches by skeleton (= end state)."""

    name = "fake"

    def __init__(self, score: Callable[[Skel], float],
                 feasible: Callable[[Skel], bool] | None = None) -> None:
        self.score = score
        self.feasible = feasible
        self.seen: set[Skel] = set()
        self.calls = 0

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:
        sk = tuple(skeleton)
        self.calls += 1
        cached = sk in self.seen
        self.seen.add(sk)
        ok = True if self.feasible is None else bool(self.feasible(sk))
        return EndStateResult(feasible=ok, cost=0.0, score=float(self.score(sk)), cached=cached)

    def keyframes(self, skeleton, end):  # pragma: no cover - not used by search
        raise NotImplementedError

    def path(self, skeleton, keyframes):  # pragma: no cover
        raise NotImplementedError

    def stats(self) -> dict:
        return {"calls": self.calls}


def weight_score(branching: int, depth: int, seed: int = 1) -> Callable[[Skel], float]:
    """Sum of random per-(position, action) weights, some negative, so the best
    stopping point is somewhere inside the tree, not always at the bottom."""
    w = np.random.default_rng(seed).normal(size=(depth, branching))
    return lambda sk: float(sum(w[i, a] for i, a in enumerate(sk)))


def brute_force_best(task: TreeTask, score: Callable[[Skel], float],
                     feasible: Callable[[Skel], bool] | None = None) -> float:
    best = -math.inf
    for s in task.all_states():
        if task.is_goal(s) and (feasible is None or feasible(s)):
            best = max(best, score(s))
    return best


def all_sequences(branching: int, depth: int):
    for k in range(depth + 1):
        yield from itertools.product(range(branching), repeat=k)
