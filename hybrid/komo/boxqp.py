"""Dense convex QPs with simple bounds only: min 1/2 x'Qx + c'x over lo <= x <= hi.

Why a solver of our own for these: the SQP's Newton restoration
(:func:`hybrid.komo.sqp._newton_restoration`) solves five of them per step, and
DAQP spends ~90% of such a solve in its setup (its Cholesky factor of Q in plain
C loops: 0.6 of 0.7 ms at 150 variables), while the solution has a median of one
active bound. LAPACK's factorization is 3-10x faster at these sizes, and a primal
active-set method on top of one factorization needs only a triangular solve per
bound that enters: each working set's solution comes from the Schur complement
``S = E'Q^{-1}E`` of its k bounds (x = x0 + Q^{-1}E mu, S mu = b - x0[W]), so no
refactorization. It is capped at a few active-set changes; a QP that needs more
goes to DAQP (warm-started) on the least-distance form with our factor, since each
change here costs a few numpy calls.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

_PAS_CHANGES = 3  # active-set changes before handing over to DAQP: measured at 60 objects,
# 3 solves 73% of the box QPs here (sum of box-QP time 232 -> 132 ms); 6 and 10 solve
# more but spend longer on the ones they do not (141, 149 ms)


def box_qp(Q: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, sense: np.ndarray,
           changes: int = _PAS_CHANGES) -> tuple[np.ndarray, int, np.ndarray]:
    """Solve the box QP (``Q`` symmetric positive definite, of which only the lower
    triangle is read; ``lo <= 0 <= hi``, so that x = 0 is a feasible start).

    Returns (x, flag, lam) in DAQP's conventions: flag 1 solved (negative: failed),
    lam the bounds' multipliers, > 0 at an upper bound and < 0 at a lower one.
    ``sense`` (DAQP's warm-start flags per bound) is only used by the DAQP fallback;
    it may be modified."""
    import daqp

    n = c.size
    L, info = lapack.dpotrf(Q, lower=1, clean=1)
    if info != 0:  # not positive definite in floating point: DAQP's own regularization
        Q = np.tril(Q) + np.tril(Q, -1).T
        x, _, flag, dinfo = daqp.solve(Q, c, np.zeros((0, n)), hi.copy(), lo.copy(), sense)
        return np.asarray(x, float), int(flag), np.asarray(dinfo["lam"], float)
    x0 = lapack.dpotrs(L, -c, lower=1)[0]  # the unconstrained minimizer
    # (the active set starts at x = 0: a box that excludes it goes to DAQP directly)
    found = _active_set(L, x0, lo, hi, changes) if (lo <= 0.0).all() and (hi >= 0.0).all() else None
    if found is not None:
        return found[0], 1, found[1]
    # many bounds active: DAQP on the same QP as a least-distance problem in u = L'(x - x0),
    # min 1/2 |u|^2 over lo - x0 <= L^{-T} u <= hi - x0, so that it gets our factor instead
    # of computing its own (measured at 60 objects: 0.93 -> ~0.25 ms per QP; the bounds
    # become dense rows, and their multipliers are the bounds' own)
    M = np.ascontiguousarray(lapack.dtrtri(L, lower=1)[0].T)
    u, _, flag, dinfo = daqp.solve(np.eye(n), np.zeros(n), M, hi - x0, lo - x0, sense)
    return M @ np.asarray(u, float) + x0, int(flag), np.asarray(dinfo["lam"], float)


def _active_set(L: np.ndarray, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                changes: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Primal active set from x = 0 with Q = L L' and x0 = -Q^{-1}c: (x, lam), or None
    after ``changes`` changes of the working set without reaching the optimum."""
    n = x0.size
    if (x0 >= lo).all() and (x0 <= hi).all():  # the unconstrained minimizer is inside
        return x0, np.zeros(n)
    x = np.zeros(n)
    W: list[int] = []  # the working set: bounds held fixed, in the order they entered
    side: list[float] = []  # +1 at hi, -1 at lo
    Z = np.empty((n, changes))  # Q^{-1} e_j for the bounds in W (W's columns of Q^{-1})
    e = np.zeros(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(changes + 1):
            k = len(W)
            if k:
                sg = np.asarray(side)
                bw = np.where(sg > 0.0, hi[W], lo[W]) - x0[W]
                S = Z[W, :k]  # Q x + c = E mu on the working set: S mu = b_W - x0_W
                # (LAPACK's LU directly, as numpy's solve calls it: ~1 instead of ~7 us at k <= 3)
                mu = bw / S[0, 0] if k == 1 else lapack.dgesv(S, bw)[2]
                xw = x0 + Z[:, :k] @ mu
            else:
                sg = mu = np.zeros(0)
                xw = x0
            p = xw - x
            p[W] = 0.0  # (the working set's bounds hold: only the free variables move)
            # the longest feasible step towards xw (a zero p gives inf or nan: never blocks)
            t = (np.where(p > 0.0, hi, lo) - x) / p
            t[p == 0.0] = np.inf
            j = int(t.argmin())
            if t[j] < 1.0:  # a bound blocks: step to it and fix it
                if k == changes:
                    return None
                x += t[j] * p
                up = bool(p[j] > 0.0)
                x[j] = hi[j] if up else lo[j]
                e[j] = 1.0
                Z[:, k] = lapack.dpotrs(L, e, lower=1)[0]
                e[j] = 0.0
                W.append(j)
                side.append(1.0 if up else -1.0)
                continue
            x = xw  # (k >= 1 here: with W empty the step towards x0, outside the box, blocks)
            # optimality: mu >= 0 at a lower bound, <= 0 at an upper one; else free the worst
            wrong = mu * sg
            if k and wrong.max() > 1e-12:
                q = int(wrong.argmax())
                del W[q], side[q]
                Z[:, q:k - 1] = Z[:, q + 1:k].copy()
                continue
            lam = np.zeros(n)
            if k:
                lam[W] = -mu  # DAQP's sign: Q x + c + lam = 0
            return x, lam
    return None
