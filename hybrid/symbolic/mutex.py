"""Mutex pairs of atoms from h^2 reachability (Haslum & Geffner 2000).

Why: the reasonable landmark orderings (:mod:`hybrid.symbolic.landmarks`) ask
whether achieving one landmark must destroy another, and that is a question
about atoms that cannot hold together. Fast Downward reads those pairs off the
invariants its translator synthesizes; we compute them directly on the ground
task: a pair {p, q} is *reachable* if both hold initially, or an action adds
p, does not delete q, and its preconditions together with q are pairwise
reachable (or it adds both). Every pair not reachable at the fixpoint is a
mutex: no reachable state holds both. The fixpoint over-approximates the
reachable pairs, so the mutexes are sound, not complete.

Pairs are rows of packed uint64 bit words, one row per atom, and the fixpoint
is a compiled sweep over the actions (numba): O(actions x words) per sweep.
Conditional effects are over-approximated (their adds as if unconditional,
their deletes ignored), negative and residual preconditions are ignored; a
task with derived predicates gets no mutexes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from hybrid.symbolic.task import Task

MAX_ATOMS = 20_000  # 20k atoms: 50 MB of pair bits; larger tasks go without mutexes


@dataclass(frozen=True)
class Mutexes:
    """``reach[p]``: packed bits of the atoms q with {p, q} reachable."""

    reach: np.ndarray  # (F, W) uint64
    single: np.ndarray  # (F,) bool: p reachable at all

    def mutex(self, p: int, q: int) -> bool:
        """No reachable state holds both p and q (p, q reachable atoms)."""
        return bool(self.single[p] and self.single[q]
                    and not (self.reach[p, q >> 6] >> np.uint64(q & 63)) & np.uint64(1))

    def row(self, p: int) -> np.ndarray:
        """Bool array over atoms: mutex with p (both reachable)."""
        F = len(self.single)
        bits = np.unpackbits(self.reach[p].view(np.uint8), bitorder="little", count=F).view(bool)
        return self.single & ~bits & bool(self.single[p])


@njit(cache=True, nogil=True)
def _h2(reach: np.ndarray, single: np.ndarray, pre: np.ndarray, add_ptr: np.ndarray,
        add_idx: np.ndarray, del_ptr: np.ndarray, del_idx: np.ndarray, max_sweeps: int) -> bool:
    """Up to ``max_sweeps`` sweeps over the actions, in place; True at the fixpoint."""
    F, W = reach.shape
    one = np.uint64(1)
    A, w = pre.shape
    M = np.empty(W, dtype=np.uint64)
    dmask = np.zeros(W, dtype=np.uint64)
    changed = True
    sweeps = 0
    while changed and sweeps < max_sweeps:
        changed = False
        sweeps += 1
        for a in range(A):
            ok = True
            for j in range(w):
                x = pre[a, j]
                if x == F:
                    continue
                if x > F or not single[x]:
                    ok = False
                    break
            if not ok:
                continue
            for j in range(w):  # preconditions pairwise reachable
                x = pre[a, j]
                if x >= F:
                    continue
                for k in range(j + 1, w):
                    y = pre[a, k]
                    if y >= F:
                        continue
                    if not (reach[x, y >> 6] >> np.uint64(y & 63)) & one:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                continue
            # M: atoms q with {x, q} reachable for every precondition x, not deleted
            first = True
            for j in range(w):
                x = pre[a, j]
                if x >= F:
                    continue
                if first:
                    M[:] = reach[x]
                    first = False
                else:
                    for t in range(W):
                        M[t] &= reach[x, t]
            if first:  # no preconditions: every reachable atom
                M[:] = 0
                for q in range(F):
                    if single[q]:
                        M[q >> 6] |= one << np.uint64(q & 63)
            for t in range(del_ptr[a], del_ptr[a + 1]):
                q = del_idx[t]
                dmask[q >> 6] |= one << np.uint64(q & 63)
            for t in range(W):
                M[t] &= ~dmask[t]
            for t in range(del_ptr[a], del_ptr[a + 1]):
                q = del_idx[t]
                dmask[q >> 6] = 0
            # the adds: reachable, pairwise reachable, and reachable with all of M
            for t in range(add_ptr[a], add_ptr[a + 1]):
                p = add_idx[t]
                if not single[p]:
                    single[p] = True
                    changed = True
                for t2 in range(add_ptr[a], add_ptr[a + 1]):
                    q = add_idx[t2]
                    if not (reach[p, q >> 6] >> np.uint64(q & 63)) & one:
                        reach[p, q >> 6] |= one << np.uint64(q & 63)
                        changed = True
                for k in range(W):
                    new = M[k] & ~reach[p, k]
                    if new:
                        reach[p, k] |= new
                        changed = True
                        # the symmetric bits: each pair is set once, so this
                        # loop's total work is bounded by the reachable pairs
                        while new:
                            low = new & (~new + one)
                            b = 0
                            v = low
                            while v > one:
                                v >>= one
                                b += 1
                            reach[k * 64 + b, p >> 6] |= one << np.uint64(p & 63)
                            new ^= low
    return not changed


def find_mutexes(task: Task, time_budget_s: float = 2.0) -> Mutexes | None:
    """The task's h^2 mutexes (cached on it), or None where they are not computed:
    derived predicates, more than :data:`MAX_ATOMS` atoms, or no fixpoint within
    ``time_budget_s`` (an unfinished fixpoint is not sound: every pair not yet
    reached would be called a mutex)."""
    if "mutexes" in task.cache:
        m = task.cache["mutexes"]
        return m if isinstance(m, Mutexes) else None
    out = _compute(task, time_budget_s)
    task.cache["mutexes"] = out if out is not None else False
    return out


def _compute(task: Task, time_budget_s: float) -> Mutexes | None:
    g = task.grounding
    F = task.num_atoms
    if len(g.derived) or F > MAX_ATOMS or F == 0:
        return None
    pre = np.ascontiguousarray(g.pre_pos, dtype=np.int64)
    add_ptr = np.asarray(g.add_ptr, dtype=np.int64)
    add_idx = np.asarray(g.add_idx, dtype=np.int64)
    cond = g.cond_effects
    if cond:  # conditional adds as if unconditional (their deletes are not in del_idx)
        adds = [add_idx[add_ptr[a]:add_ptr[a + 1]] for a in range(len(pre))]
        for a, lst in cond.items():
            adds[a] = np.unique(np.concatenate([adds[a], *[np.asarray(c.add, dtype=np.int64)
                                                           for c in lst]]))
        n = np.array([len(x) for x in adds], dtype=np.int64)
        add_ptr = np.r_[0, np.cumsum(n)].astype(np.int64)
        add_idx = np.concatenate(adds).astype(np.int64) if len(adds) else add_idx
    init = task.bits(task.init)[:F].copy()
    W = (F + 63) >> 6
    row = np.zeros(W * 64, dtype=bool)
    row[:F] = init
    reach = np.zeros((F, W), dtype=np.uint64)
    reach[init] = np.packbits(row, bitorder="little").view(np.uint64)
    single = init.copy()
    dptr = np.asarray(g.del_ptr, dtype=np.int64)
    didx = np.asarray(g.del_idx, dtype=np.int64)
    t0 = time.perf_counter()
    # one sweep at a time, so that the time budget is honoured between them
    while not _h2(reach, single, pre, add_ptr, add_idx, dptr, didx, 1):
        if time.perf_counter() - t0 > time_budget_s:
            return None
    return Mutexes(reach, single)


def warm_up() -> None:
    """Compile (or load from the disk cache) the h^2 kernel, on a one-atom task."""
    reach = np.zeros((1, 1), dtype=np.uint64)
    single = np.zeros(1, dtype=bool)
    idx = np.zeros(1, dtype=np.int64)
    _h2(reach, single, np.array([[1]], dtype=np.int64), np.array([0, 1], dtype=np.int64), idx,
        np.array([0, 0], dtype=np.int64), idx[:0], 4)
