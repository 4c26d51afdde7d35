"""Fact landmarks and the landmark-count heuristic (LAMA's second heuristic).

A *landmark* is an atom every plan makes true at some point. Found by
backchaining from the goal (after Richter, Helmert and Westphal, fact
landmarks only): for a landmark ``p`` not true initially, the *first achievers*
are the actions adding ``p`` that are reachable in the delete relaxation
without ``p`` (one vectorized fixpoint per landmark); a precondition shared by
all of them must be true before ``p`` is first achieved, so it is a landmark
ordered greedy-necessarily before ``p``.

``lmcount`` is path-dependent: a landmark is *accepted* once it was true in a
state on the path while its predecessors were accepted; the heuristic counts
the landmarks not accepted plus the accepted ones required again (goals that
are false now, and predecessors of unaccepted landmarks that are false now).
Each evaluation is a handful of array operations over the landmarks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hybrid.symbolic.task import State, Task


@dataclass(frozen=True)
class Landmarks:
    atoms: np.ndarray  # (L, k) atom ids of each (disjunctive) landmark, padded with F+1
    parents: np.ndarray  # (L, w) landmark indices that must come first, padded with L
    is_goal: np.ndarray  # (L,) bool

    @property
    def size(self) -> int:
        return len(self.atoms)


MAX_DISJUNCTION = 4  # atoms of one disjunctive landmark (as Fast Downward's lm_rhw)


def find_landmarks(task: Task, max_landmarks: int = 2000, time_budget_s: float = 2.0) -> Landmarks:
    """Fact and disjunctive landmarks of the task (cached on it).

    A disjunctive landmark ``{p1, ..}``: every first achiever of a landmark has a
    precondition of one predicate, so one of those atoms must be true first
    (gripper: ``(carry b left)`` or ``(carry b right)`` before ``(at b roomb)``)."""
    lm = task.cache.get("landmarks")
    if isinstance(lm, Landmarks):
        return lm
    g = task.grounding
    F = task.num_atoms
    pre, _, add_ptr, add_idx, _ = task.relaxed_arrays()
    n_act = len(pre)
    add_owner = np.repeat(np.arange(n_act), np.diff(add_ptr))
    b0 = task.bits(task.init)
    pred_of = np.r_[g.atom_pred, -1, -1]
    t0 = time.perf_counter()

    def first_achievers(S: frozenset[int]) -> np.ndarray:
        hits = np.isin(add_idx, np.fromiter(S, dtype=np.int64))
        allowed = np.ones(n_act, dtype=bool)
        allowed[add_owner[hits]] = False
        reached = b0.copy()
        reached[F + 1] = False
        done = np.zeros(n_act, dtype=bool)
        while True:
            en = allowed & ~done & reached[pre].all(axis=1)
            if not en.any():
                break
            done |= en
            reached[add_idx[en[add_owner]]] = True
        ach = np.unique(add_owner[hits])
        return ach[reached[pre[ach]].all(axis=1)] if len(ach) else ach

    index: dict[frozenset[int], int] = {}
    order: list[frozenset[int]] = []
    parents: dict[int, set[int]] = {}
    queue: list[frozenset[int]] = []
    facts: set[int] = set()

    def add(S: frozenset[int]) -> int:
        if S not in index:
            index[S] = len(order)
            order.append(S)
            queue.append(S)
            if len(S) == 1:
                facts.update(S)
        return index[S]

    for p in np.asarray(g.goal_pos).tolist():
        add(frozenset([int(p)]))
    while queue and len(order) < max_landmarks and time.perf_counter() - t0 < time_budget_s:
        S = queue.pop(0)
        if b0[list(S)].any():
            continue
        ach = first_achievers(S)
        if not len(ach):
            continue  # relaxed-unreachable: h_ff reports the dead end
        P = pre[ach]
        rows = [set(r[r < F].tolist()) for r in P]
        shared = set.intersection(*rows)
        me = index[S]
        for q in sorted(shared):
            parents.setdefault(me, set()).add(add(frozenset([q])))
        by_pred: dict[int, list[set[int]]] = {}
        for r in rows:
            for p in r - shared:
                by_pred.setdefault(int(pred_of[p]), [])
        for pr in by_pred:
            per = [{p for p in r - shared if pred_of[p] == pr} for r in rows]
            if any(not x for x in per):
                continue
            D = frozenset(set().union(*per))
            if 2 <= len(D) <= MAX_DISJUNCTION and not (D & facts) and not b0[list(D)].any():
                parents.setdefault(me, set()).add(add(D))
    L = len(order)
    w = max((len(v) for v in parents.values()), default=0)
    par = np.full((L, max(w, 1)), L, dtype=np.int64)
    for i, ps in parents.items():
        ps.discard(i)
        par[i, :len(ps)] = sorted(ps)
    k = max((len(S) for S in order), default=1)
    atoms = np.full((L, k), F + 1, dtype=np.int64)
    for i, S in enumerate(order):
        atoms[i, :len(S)] = sorted(S)
    goal = set(np.asarray(g.goal_pos).tolist())
    is_goal = np.array([len(S) == 1 and next(iter(S)) in goal for S in order], dtype=bool)
    lm = Landmarks(atoms, par, is_goal)
    task.cache["landmarks"] = lm
    return lm


class LandmarkCount:
    """``lmcount`` over one search: ``start(state)`` then ``child(parent_acc, state)``.

    Accepted sets are bool arrays of length L + 1 (slot L: always true, the
    padding of ``parents``)."""

    def __init__(self, task: Task):
        self.task = task
        self.lm = find_landmarks(task)
        self.L = self.lm.size
        g = task.grounding
        self._add_ptr, self._add_idx = g.add_ptr, g.add_idx

    def accept(self, acc_parent: np.ndarray | None, b: np.ndarray) -> np.ndarray:
        lm = self.lm
        true_now = b[lm.atoms].any(axis=1)
        if acc_parent is None:
            acc = np.zeros(self.L + 1, dtype=bool)
            acc[self.L] = True
            acc[: self.L] = true_now  # initially true landmarks are accepted
            return acc
        ok = acc_parent[lm.parents].all(axis=1)
        acc = acc_parent.copy()
        acc[: self.L] |= true_now & ok
        return acc

    def value(self, acc: np.ndarray, b: np.ndarray) -> float:
        lm = self.lm
        a = acc[: self.L]
        true_now = b[lm.atoms].any(axis=1)
        need = np.zeros(self.L + 1, dtype=bool)
        need[lm.parents[~a]] = True
        again = a & ~true_now & (lm.is_goal | need[: self.L])
        return float((~a).sum() + again.sum())

    def preferred(self, acc: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The actions (of ``actions``) that add a landmark not accepted yet whose
        predecessors are accepted."""
        lm = self.lm
        if not len(actions):
            return actions
        a = acc[: self.L]
        ready = ~a & acc[lm.parents].all(axis=1)
        if not ready.any():
            return actions[:0]
        want = np.zeros(self.task.num_atoms + 2, dtype=bool)
        want[lm.atoms[ready].ravel()] = True
        want[self.task.num_atoms + 1] = False
        lo = self._add_ptr[actions]
        n = self._add_ptr[actions + 1] - lo
        if not n.sum():
            return actions[:0]
        pos = np.repeat(lo - n.cumsum() + n, n) + np.arange(int(n.sum()))
        hit = want[self._add_idx[pos]]
        owner = np.repeat(np.arange(len(actions)), n)
        sel = np.zeros(len(actions), dtype=bool)
        sel[owner[hit]] = True
        return actions[sel]


def lm_count(task: Task, state: State) -> float:
    """lmcount of a state reached from the initial state with nothing else known
    (accepted = the landmarks true initially or now): for tests and one-off use."""
    h = LandmarkCount(task)
    acc = h.accept(None, task.bits(task.init))
    b = task.bits(state)
    acc = h.accept(acc, b)
    return h.value(acc, b)
