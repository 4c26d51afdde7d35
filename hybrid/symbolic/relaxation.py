"""Compiled kernels of the delete relaxation: h_add / h_max fixpoint and relaxed plan.

Why compiled: the fixpoint is a generalized Dijkstra (Knuth 1977) over atoms,
a priority queue with one pop per atom and one evaluation per action. Its
work is O(actions x preconditions) per state, but its dependency chain is as
long as the relaxed depth, so a numpy formulation needs one array pass per
layer (40-60 on blocks of 50 towers: 2 ms a state). Search calls it once per
evaluated state, tens of thousands of times, so this one loop is compiled with
numba (as Fast Downward's is C++); everything around it stays numpy.

The kernels take flat int arrays only (built once per task by
:mod:`hybrid.symbolic.heuristics`) and give exactly the least fixpoint the
textbook Bellman-Ford gives: the same sums in the same order (preconditions in
column order, then the action's cost), so values are bit-identical.
Compilation is cached on disk (``cache=True``); the first call in a fresh
checkout compiles for a few seconds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

INF = np.inf


@njit(cache=True, nogil=True)
def _push(hv: np.ndarray, ha: np.ndarray, n: int, v: float, q: int) -> int:
    i = n
    hv[i] = v
    ha[i] = q
    while i > 0:
        p = (i - 1) >> 1
        if hv[p] <= hv[i]:
            break
        hv[p], hv[i] = hv[i], hv[p]
        ha[p], ha[i] = ha[i], ha[p]
        i = p
    return n + 1


@njit(cache=True, nogil=True)
def _pop(hv: np.ndarray, ha: np.ndarray, n: int) -> int:
    n -= 1
    hv[0] = hv[n]
    ha[0] = ha[n]
    i = 0
    while True:
        lft = 2 * i + 1
        if lft >= n:
            break
        m = lft
        if lft + 1 < n and hv[lft + 1] < hv[lft]:
            m = lft + 1
        if hv[i] <= hv[m]:
            break
        hv[m], hv[i] = hv[i], hv[m]
        ha[m], ha[i] = ha[i], ha[m]
        i = m
    return n


@njit(cache=True, nogil=True)
def _value(a: int, c: np.ndarray, pre: np.ndarray, cost: np.ndarray, use_max: bool) -> float:
    """The action's relaxed cost: its preconditions' costs summed (or their max) in
    column order, then its own cost (the order Bellman-Ford uses: same bits)."""
    v = c[pre[a, 0]]
    for j in range(1, pre.shape[1]):
        v = max(v, c[pre[a, j]]) if use_max else v + c[pre[a, j]]
    return v + cost[a]


@njit(cache=True, nogil=True)
def fixpoint(b: np.ndarray, pre: np.ndarray, cost: np.ndarray, unsat0: np.ndarray,
             use_ptr: np.ndarray, use_act: np.ndarray, add_ptr: np.ndarray,
             add_idx: np.ndarray, use_max: bool, goal: np.ndarray, goals: int,
             buckets: int) -> tuple[np.ndarray, np.ndarray, bool]:
    """Atom costs ``c`` (F+2: slot F is 0, slot F+1 inf), action costs ``ac``, and
    whether the run completed (False only with buckets, see below).

    ``b``: the state's bool array (F+2); ``pre`` (A, w) padded with F (free) or
    F+1 (never); CSR ``use``: atom -> the actions with it in ``pre``, over F+1
    rows, row F holding the actions without preconditions; ``unsat0``: how
    many rows of ``use`` name each action. An action is evaluated once, when
    its last precondition is popped: its value is final then.

    The queue: a binary heap (``buckets`` = 0), or for whole-number costs a
    bucket queue (Dial) over the values 0 .. ``buckets``-1, O(1) a pop, 30-40%
    faster on blocks; a value past the last bucket ends the run with False
    (the caller retries with more buckets, or the heap).

    Early stop (``goals`` >= 0, the number of distinct atoms marked in the
    bool array ``goal``): once every goal atom is popped, the atoms up to the
    dearest goal's cost G are finished and the rest left. Every atom of cost
    <= G and every action of cost <= G is then final, which is all a relaxed
    plan reads (its atoms cost at most G, and so do their best supporters, ties
    included), so h_add, h_max, h_ff and the helpful actions are unchanged;
    atoms dearer than G keep upper bounds. ``goals`` < 0: the whole fixpoint."""
    F = b.shape[0] - 2
    c = np.full(F + 2, INF)
    ac = np.full(pre.shape[0], INF)
    unsat = unsat0.copy()
    done = np.zeros(F + 1, dtype=np.bool_)
    size = F + add_idx.shape[0] + 2  # pushes: the true atoms, one per (action, add)
    heap = buckets == 0
    hv = np.empty(size if heap else 0)  # heap: values and atoms
    ha = np.empty(size if heap else 0, dtype=np.int64)
    nxt = np.empty(0 if heap else size, dtype=np.int64)  # buckets: a linked list each
    ent = np.empty(0 if heap else size, dtype=np.int64)
    head = np.full(buckets, -1, dtype=np.int64)
    n = 0  # heap size, or bucket entries used
    for p in range(F + 1):
        if b[p]:  # b[F] is always true: the free actions' row
            c[p] = 0.0
            if heap:
                n = _push(hv, ha, n, 0.0, p)
            else:
                ent[n] = p
                nxt[n] = head[0]
                head[0] = n
                n += 1
    top = 0  # buckets: the highest in use, and the one being emptied
    cur = 0
    left = goals
    stop = 0.0 if goals == 0 else INF  # G, once known
    while True:
        if heap:
            if n == 0:
                break
            cv = hv[0]
            p = ha[0]
            n = _pop(hv, ha, n)
        else:
            while cur <= top and head[cur] < 0:
                cur += 1
            if cur > top:
                break
            e = head[cur]
            head[cur] = nxt[e]
            p = ent[e]
            cv = float(cur)
        if cv > stop:
            break
        if done[p] or cv > c[p]:
            continue  # a stale entry: p was lowered after this push
        done[p] = True
        if left > 0 and goal[p]:
            left -= 1
            if left == 0:
                stop = cv
        for u in range(use_ptr[p], use_ptr[p + 1]):
            a = use_act[u]
            unsat[a] -= 1
            if unsat[a] != 0:
                continue
            v = _value(a, c, pre, cost, use_max)
            ac[a] = v
            for t in range(add_ptr[a], add_ptr[a + 1]):
                q = add_idx[t]
                if v < c[q]:
                    c[q] = v
                    if v > stop:
                        continue  # past the early stop: never popped
                    if heap:
                        n = _push(hv, ha, n, v, q)
                        continue
                    iv = int(v)
                    if iv >= buckets:
                        return c, ac, False
                    ent[n] = q
                    nxt[n] = head[iv]
                    head[iv] = n
                    n += 1
                    top = max(top, iv)
    return c, ac, True


@njit(cache=True, nogil=True)
def relaxed_plan(c: np.ndarray, ac: np.ndarray, goal: np.ndarray, pre: np.ndarray,
                 ach_ptr: np.ndarray, owners: np.ndarray) -> np.ndarray:
    """The relaxed plan's actions, ascending: the closure of the goal atoms of cost
    > 0 under "an atom's best supporter, and that supporter's preconditions of
    cost > 0". A best supporter is an atom's cheapest achiever, the first in
    ``owners`` order on ties (CSR ``ach``: atom -> achievers, ascending).
    Assumes every goal atom has a finite cost (the caller checks)."""
    F = c.shape[0] - 2
    A, w = pre.shape
    chosen = np.zeros(A, dtype=np.bool_)
    opened = np.zeros(F + 2, dtype=np.bool_)
    stack = np.empty(F + 2, dtype=np.int64)
    n = 0
    for k in range(goal.shape[0]):
        g = goal[k]
        if c[g] > 0.0 and not opened[g]:
            opened[g] = True
            stack[n] = g
            n += 1
    count = 0
    while n > 0:
        n -= 1
        q = stack[n]
        best = -1
        bv = INF
        for t in range(ach_ptr[q], ach_ptr[q + 1]):
            a = owners[t]
            if ac[a] < bv:
                bv = ac[a]
                best = a
        if best < 0 or chosen[best]:
            continue
        chosen[best] = True
        count += 1
        for j in range(w):
            x = pre[best, j]
            if x < F and c[x] > 0.0 and not opened[x]:
                opened[x] = True
                stack[n] = x
                n += 1
    out = np.empty(count, dtype=np.int64)
    k = 0
    for a in range(A):
        if chosen[a]:
            out[k] = a
            k += 1
    return out


def warm_up() -> None:
    """Compile (or load from the disk cache) every kernel of this module, on a
    one-atom task: for benchmarks, so that compiling is not timed as search."""
    b = np.array([False, True, False])
    pre = np.array([[1]], dtype=np.int64)
    cost = np.ones(1)
    unsat = np.ones(1, dtype=np.int64)
    use_ptr = np.array([0, 0, 1], dtype=np.int64)
    use_act = np.zeros(1, dtype=np.int64)
    add_ptr = np.array([0, 1], dtype=np.int64)
    add_idx = np.zeros(1, dtype=np.int64)
    goal = np.array([True, False])
    for use_max in (False, True):
        for buckets in (0, 64):
            c, ac, _ = fixpoint(b, pre, cost, unsat, use_ptr, use_act, add_ptr, add_idx,
                                use_max, goal, 1, buckets)
    relaxed_plan(c, ac, add_idx, pre, np.array([0, 1, 1, 1], dtype=np.int64), use_act)
