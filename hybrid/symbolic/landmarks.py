"""Fact landmarks and the landmark-count heuristic (LAMA's second heuristic).

A *landmark* is an atom every plan makes true at some point. Found by
backchaining from the goal (after Richter, Helmert and Westphal, fact
landmarks only): for a landmark ``p`` not true initially, the *first achievers*
are the actions adding ``p`` that are reachable in the delete relaxation
without ``p`` (one vectorized fixpoint per landmark); a precondition shared by
all of them must be true before ``p`` is first achieved, so it is a landmark
ordered greedy-necessarily before ``p``.

Reasonable orderings (:func:`reasonable_orderings`) are added on top: "B is
best achieved after A", because achieving A would destroy B.

``lmcount`` is path-dependent (:class:`LandmarkCount`): each search node
carries which landmarks were ever true on its path (past) and which are still
to be achieved (future), progressed from its parent's as Fast Downward's
landmark status manager does; the heuristic counts the future landmarks.
Each evaluation is a handful of array operations over the landmarks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from hybrid.symbolic.task import State, Task


@dataclass(frozen=True)
class Landmarks:
    atoms: np.ndarray  # (L, k) atom ids of each (disjunctive) landmark, padded with F+1
    parents: np.ndarray  # (L, w) greedy-necessary predecessors, padded with L
    is_goal: np.ndarray  # (L,) bool
    reasonable: np.ndarray = field(  # (R, 2) orderings tail ->r head
        default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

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
    from hybrid.symbolic import relaxation as kernels
    from hybrid.symbolic.heuristics import _relaxed

    R = _relaxed(task, unit=True)
    pre = R.pre
    b0 = task.bits(task.init)
    pred_of = np.r_[g.atom_pred, -1, -1]
    never = np.int64(1) << 40
    t0 = time.perf_counter()

    def first_achievers(S: frozenset[int]) -> np.ndarray:
        """The achievers of S reachable in the relaxation without any action adding
        S: one compiled h_max fixpoint (hybrid.symbolic.relaxation) with those
        actions barred (their precondition count out of reach)."""
        ids = np.fromiter(S, dtype=np.int64)
        ach = np.unique(R.owners[_ranges(R.ach_ptr, ids)])
        if not len(ach):
            return ach
        unsat = R.unsat.copy()
        unsat[ach] = never
        c, _, _ = kernels.fixpoint(b0, pre, R.cost, unsat, R.use_ptr, R.use_act,
                                       R.add_ptr, R.add_idx, True, R.goal_mask, -1, F + 2)
        return ach[np.isfinite(c[pre[ach]]).all(axis=1)]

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
    lm = replace(lm, reasonable=reasonable_orderings(task, lm))
    task.cache["landmarks"] = lm
    return lm


def _ranges(ptr: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Positions ``ptr[i] .. ptr[i+1]-1`` for every i in ``ids``, concatenated."""
    lo = ptr[ids]
    n = ptr[ids + 1] - lo
    total = int(n.sum())
    if not total:
        return lo[:0]
    return np.repeat(lo - n.cumsum() + n, n) + np.arange(total)


def _shared_effects(task: Task, atoms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per atom i of ``atoms``: the atoms every one of its achievers adds (besides
    it), and those every achiever deletes and does not add back, as flat pairs
    (i, atom) ``(add_i, add_atom, del_i, del_atom)``. Achievers: the ground
    actions adding the atom (unconditionally or in a conditional effect) that
    are reachable in the delete relaxation; their shared effects are the
    unconditional ones. An atom some derived rule achieves shares none. One
    pass over all (atom, achiever, effect) triples, counted by ``np.unique``."""
    from hybrid.symbolic.heuristics import _relaxed

    g = task.grounding
    F = task.num_atoms
    R = _relaxed(task)
    atoms = np.asarray(atoms, dtype=np.int64)
    # achievers of each atom: relaxed rows, mapped to their real action (-1: a rule)
    rows = _ranges(R.ach_ptr, atoms)
    owner_of = np.repeat(np.arange(len(atoms)), R.ach_ptr[atoms + 1] - R.ach_ptr[atoms])
    acts = R.owner[R.owners[rows]]
    ruled = np.zeros(len(atoms), dtype=bool)
    ruled[owner_of[acts < 0]] = True
    pair = np.unique(owner_of[acts >= 0] * (g.num_actions + 1) + acts[acts >= 0])
    pi, pa = pair // (g.num_actions + 1), pair % (g.num_actions + 1)
    n_ach = np.bincount(pi, minlength=len(atoms))
    add_ptr, add_idx = np.asarray(g.add_ptr, dtype=np.int64), np.asarray(g.add_idx)
    del_ptr, del_idx = np.asarray(g.del_ptr), np.asarray(g.del_idx)
    A = g.num_actions
    # effective deletes of every action: deletes it does not add back
    d_own = np.repeat(np.arange(A), np.diff(del_ptr))
    a_own = np.repeat(np.arange(A), np.diff(add_ptr))
    eff = ~np.isin(d_own * (F + 2) + del_idx, a_own * (F + 2) + add_idx)
    e_ptr = np.r_[0, np.cumsum(np.bincount(d_own[eff], minlength=A))].astype(np.int64)
    e_idx = del_idx[eff]

    def shared(ptr: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = _ranges(ptr, pa)
        who = np.repeat(pi, ptr[pa + 1] - ptr[pa])
        key, cnt = np.unique(who * (F + 2) + idx[pos], return_counts=True)
        i, atom = key // (F + 2), key % (F + 2)
        ok = (cnt == n_ach[i]) & ~ruled[i] & (atom != atoms[i])
        return i[ok], atom[ok]

    ai, aa = shared(add_ptr, add_idx)
    di, da = shared(e_ptr, e_idx)
    return ai, aa, di, da


def reasonable_orderings(task: Task, lm: Landmarks) -> np.ndarray:
    """Reasonable orderings A ->r B (after Hoffmann, Porteous and Sebastia 2004, as
    Fast Downward approximates them): B is a goal and A interferes with it, or B
    is a greedy-necessary predecessor of a landmark C and A is another
    predecessor of C, or an ancestor of one. *A interferes with B* when
    achieving A while B holds destroys B: A and B are mutex, every achiever of
    A also adds an atom mutex with B, or every achiever of A deletes B. Only
    single-atom landmarks take part. Blocksworld's goals get their tower order
    from these (on b c before on a b: stacking b needs b clear). Mutexes from
    :func:`hybrid.symbolic.mutex.find_mutexes`; without them only the last
    test is made."""
    from hybrid.symbolic.mutex import find_mutexes

    F = task.num_atoms
    L = lm.size
    single = (lm.atoms < F).sum(axis=1) == 1
    ids = np.flatnonzero(single)
    if len(ids) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    atom = lm.atoms[ids].min(axis=1)  # the one real atom (padding is F+1)
    e_owner, e_flat, d_owner, d_flat = _shared_effects(task, atom)
    mx = find_mutexes(task)

    def interferes(cand: np.ndarray, b: int) -> np.ndarray:
        """For candidate positions ``cand`` (into ids): does each interfere with atom b?"""
        hit_any = np.zeros(len(ids), dtype=bool)
        hit_any[d_owner[d_flat == b]] = True  # every achiever deletes b
        if mx is not None:
            row = mx.row(b)
            hit_any[row[atom]] = True  # mutex with b
            m = row[e_flat] & (e_flat != b)
            hit_any[e_owner[m]] = True  # every achiever adds an atom mutex with b
        return hit_any[cand]

    pos = {int(l): i for i, l in enumerate(ids.tolist())}
    parents: list[set[int]] = [set() for _ in range(L)]
    children: list[set[int]] = [set() for _ in range(L)]
    for h in range(L):
        for t in lm.parents[h].tolist():
            if t < L:
                parents[h].add(t)
                children[t].add(h)
    memo: dict[int, set[int]] = {}

    def ancestors(x: int) -> set[int]:
        if x not in memo:
            out: set[int] = set()
            stack = list(parents[x])
            while stack:
                y = stack.pop()
                if y not in out:
                    out.add(y)
                    stack.extend(parents[y])
            memo[x] = out
        return memo[x]

    edges: set[tuple[int, int]] = set()
    everyone = np.arange(len(ids))
    for i, B in enumerate(ids.tolist()):
        b = int(atom[i])
        if lm.is_goal[B]:
            cand = everyone[everyone != i]
        else:
            pool: set[int] = set()
            for C in children[B]:
                for P in parents[C]:
                    if P != B and single[P]:
                        pool.add(P)
                        pool |= ancestors(P)
            cand = np.array(sorted(pos[x] for x in pool if x in pos and x != B), dtype=np.int64)
        if not len(cand):
            continue
        for j in cand[interferes(cand, b)].tolist():
            A = int(ids[j])
            if A not in parents[B]:  # a greedy-necessary ordering is already stronger
                edges.add((A, B))
    if not edges:
        return np.zeros((0, 2), dtype=np.int64)
    return np.array(sorted(edges), dtype=np.int64)


class LandmarkCount:
    """LAMA's landmark-sum heuristic with unit landmark costs, over one search.

    A node's status is two bool arrays over the landmarks, ``past`` (true in some
    state of the path) and ``fut`` (to be achieved, again or for the first time),
    progressed from the parent's as Fast Downward does: a future landmark true
    now is no longer future; a goal false now is future; the tail of a
    greedy-necessary ordering false now is future while its head is not past;
    the head of a reasonable ordering is future while its tail is not past. The
    value is the number of future landmarks."""

    def __init__(self, task: Task):
        self.task = task
        self.lm = find_landmarks(task)
        self.L = self.lm.size
        g = task.grounding
        self._add_ptr, self._add_idx = g.add_ptr, g.add_idx
        L = self.L
        par = self.lm.parents
        rows, cols = np.nonzero(par < L)
        self._gn_tail, self._gn_head = par[rows, cols], rows  # tail ->gn head
        r = self.lm.reasonable
        self._r_tail, self._r_head = r[:, 0], r[:, 1]
        has_parent = np.zeros(L, dtype=bool)
        has_parent[self._gn_head] = True
        has_parent[self._r_head] = True
        self._has_parent = has_parent

    def progress(self, status: np.ndarray | None, b: np.ndarray) -> np.ndarray:
        """The status (2, L): row 0 past, row 1 future, of a state with bits ``b``
        reached from a node with ``status`` (None: ``b`` is the initial state)."""
        lm = self.lm
        true_now = b[lm.atoms].any(axis=1)
        out = np.empty((2, self.L), dtype=bool)
        past, fut = out[0], out[1]
        if status is None:
            past[:] = true_now
            fut[:] = ~true_now | self._has_parent
            return out
        np.logical_or(status[0], true_now, out=past)
        np.logical_and(status[1], ~true_now, out=fut)
        fut |= lm.is_goal & ~true_now
        t = self._gn_tail
        fut[t[~past[self._gn_head] & ~true_now[t]]] = True
        fut[self._r_head[~past[self._r_tail]]] = True
        return out

    def value(self, status: np.ndarray, b: np.ndarray) -> float:
        return float(status[1].sum())

    def preferred(self, status: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """The actions (of ``actions``) that add a future landmark whose
        greedy-necessary predecessors are past."""
        lm = self.lm
        if not len(actions):
            return actions
        past = np.r_[status[0], True]
        ready = status[1] & past[lm.parents].all(axis=1)
        if not ready.any():
            return actions[:0]
        want = np.zeros(self.task.num_atoms + 2, dtype=bool)
        want[lm.atoms[ready].ravel()] = True
        want[self.task.num_atoms + 1] = False
        pos = _ranges(self._add_ptr, actions)
        if not len(pos):
            return actions[:0]
        hit = want[self._add_idx[pos]]
        owner = np.repeat(np.arange(len(actions)), self._add_ptr[actions + 1] - self._add_ptr[actions])
        sel = np.zeros(len(actions), dtype=bool)
        sel[owner[hit]] = True
        return actions[sel]


def lm_count(task: Task, state: State) -> float:
    """lmcount of a state as if reached from the initial state in one step (past:
    the landmarks true initially or now): for tests and one-off use."""
    h = LandmarkCount(task)
    st = h.progress(None, task.bits(task.init))
    b = task.bits(state)
    st = h.progress(st, b)
    return h.value(st, b)
