"""A trust-region SQP solver for small, dense NLPs (level 1's end-state problems).

Why a second solver next to the augmented Lagrangian (:mod:`hybrid.komo.solver`):
level 1's psi has hundreds of inequality rows over a few dozen to a few hundred
variables (support areas, separations, centre-of-mass regions), many of them
active at the optimum. The AL's Gauss-Newton sees only the rows that are
violated at the current point, so every change of the active set costs
rejected steps and growing penalties: measured on random full tower rollouts,
150-400 iterations per end state. Here each step solves the Gauss-Newton model
*with every nearly active row linearized as a constraint* (a convex QP, dense,
solved by DAQP's dual active-set method in 0.1-1 ms at these sizes, warm-started
from the previous active set; clarabel on sparse data above ``dense_max_dim``
variables), so the active set is found by the QP, not by trial and error:
5-30 iterations.

The QP's Hessian is Gauss-Newton's ``2 J_s^T J_s`` plus, when the NLP provides
``curvature(x, w)`` (a PSD approximation of ``sum_i w_i Hess(phi_i)``), the
curvature of the rows that were active in the last QP, weighted by their
multipliers: the Lagrangian's Hessian. Why: psi's stability rows keep a centre of
mass within a post's disc of ~2 cm radius, so the linearization errs by
``|step|^2 / (2 r)`` along the rim, and without the curvature the steps along an
active rim were rejected over and over (trust boxes of ~1e-3 m, f creeping down
1e-3 per step; measured: 58 -> 33 iterations on such a 30-object end state).

Globalization: an l1 merit ``f + M (sum|h| + sum max(0, g))`` with a box trust
region (M grows to twice the largest QP multiplier, so a QP step is a descent
direction of the merit); a step that fails on the constraints' curvature gets one
second-order correction before it is rejected. When the linearized constraints
have no solution in the trust box, a *restoration* step minimizes the model's
squared violation instead (DAQP soft constraints; above ``newton_restoration_dim``
variables a few semismooth Newton steps on the same model with the constraints'
curvature, which halves the restoration steps there, with bound-constrained QPs
from :mod:`hybrid.komo.boxqp`); if restoration stops making
progress at a clearly positive violation, the problem is reported infeasible
(locally: no proof, as with any local solver). A row is passed to the QP only if
it can reach zero within the trust box (``g + |J| delta >= 0``), and the first QP
of a step only with the rows close to active (others are added if the step
violates them), which keeps the QPs small. Search needs f to ~1e-3, so a solve
also ends once it is feasible with margin and f has settled. A clearly infeasible
start begins with restoration (its hard QP is nearly always infeasible).

What a solve reuses, since at these sizes allocation and setup cost as much as
the arithmetic: DAQP's workspace when a QP repeats the previous one's data but
for its bounds (a second-order correction, a rejected step), two dense
Jacobian buffers, the current point's and a trial's (``evaluate_dense(x, out=)``),
and the QP arrays.
Where the remaining time goes, and which alternatives were measured and
rejected: ``docs/level1.md``.

Reports the same :class:`~hybrid.komo.nlp.SolveResult` as the AL solver, with the
same strict per-constraint feasibility rule.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.linalg import blas

from hybrid.komo.boxqp import box_qp
from hybrid.komo.nlp import EQ, INEQ, SOS, SolveResult, Tolerances, abilities, violations

_INF = 1e30
_CLARABEL_TOL = 1e-6
_SENSE_EQ = 5  # DAQP: equality constraint
_SENSE_ACTIVE = 1  # DAQP: start with this constraint active (warm start)...
_SENSE_LOWER = 2  # ...at its lower bound
_SENSE_SOFT = 8  # DAQP: soft constraint (violation penalized quadratically)


@dataclass
class SQPOptions:
    """Knobs of :func:`solve_sqp` (defaults tuned on ``hybrid bench lgp-end``)."""

    max_iterations: int = 60  # QP solves (= evaluations - 1 at most)
    trust: float = 0.2  # initial trust-box half width, in the units of x
    trust_min: float = 1e-7
    trust_max: float = 10.0
    accept: float = 0.1  # accept a step when actual/predicted merit decrease exceeds this
    expand: float = 0.75  # ...and widen the box when it exceeds this at the box boundary
    step_tol: float = 1e-4  # converged: an accepted step shorter than this (max norm)
    rel_decrease_tol: float = 1e-7  # converged: the model predicts less than this relative decrease
    reg: float = 1e-6  # Hessian regularization (directions without cost, e.g. a free yaw)
    penalty: float = 10.0  # initial l1 penalty M
    near_margin: float = 1e-9  # rows that cannot reach -margin within the box are left out
    screen: float = 1.0  # first QP only with rows within this of active (0: all near rows)
    good_enough_violation: float = 5e-4  # with f_tol: stop once this feasible and f settled
    f_tol: float = 1e-4  # (0 disables the rule: polish to step_tol / rel_decrease_tol)
    f_window: int = 5  # ...or f fell by less than f_window_tol (relative) over this many
    f_window_tol: float = 1e-3  # feasible steps (a sub-tower sliding along a flat valley)
    dense_max_dim: int = 200  # above: sparse Jacobians and clarabel for the QPs (measured at
    # 100 objects, ~230 variables: DAQP, warm-started, 3x slower per end state than clarabel)
    shrink: float = 0.3  # a poor step (ratio < 0.25) shrinks the box to this times its length
    # (measured against 0.5: 15% fewer iterations on random rollouts, the same feasible set)
    curvature: bool = True  # add the NLP's constraint curvature (``nlp.curvature``) to the QP Hessian
    second_order: bool = True  # try a second-order correction before rejecting a step
    restore_first: bool = True  # a start violating a row by more than this...
    restore_first_violation: float = 5e-3  # ...takes a restoration step first
    restoration_screen_rows: float = 4.0  # restoration QPs screened above this many near rows per variable
    newton_restoration_dim: int = 60  # above this many variables, restoration by semismooth Newton
    # with the constraints' curvature (:func:`_newton_restoration`) instead of DAQP's soft QP.
    # Measured on random full rollouts (min of 2 repeats per end state): 40 / 60 / 100 objects
    # 36 -> 18, 116 -> 52, 246 -> 156 ms, iterations 202 -> 147, 166 -> 94, 80 -> 50; feasible
    # structures on 32 fresh end states each at 35 / 40 / 50 objects: 15 / 12 / 7 against the
    # soft QP's 14 / 11 / 6. From 60 variables (25-30 objects) with ``newton_switch``: restoration
    # iterations at 30 objects 366 -> 258, time -11% (interleaved, min of 3), feasible structures
    # on 32 fresh end states at 25 / 30 objects 22 / 18 against 21 / 18; below, the soft QP is
    # as fast (the Newton steps' box QPs cost more than the iterations they save)
    newton_switch: float = 0.05  # after a Newton restoration step, try the step's QP again once
    # the linearized violation left is below this fraction of the violation (the soft QP's test,
    # 1e-3, waits there until the point is feasible: the curvature term keeps the linear residual
    # of the Newton step positive, and restoration overshot into costly points; measured with
    # 0.05: feasible structures on 32 fresh end states at 35 objects 17 against 15, f lower)
    newton_restoration_steps: int = 5  # Newton steps per restoration step (3 is faster but finds fewer
    # feasible structures at 40-50 objects: 9 and 3 of 32 against 11 and 6; 5: 12 and 7; 10: slower)
    restoration_patience: int = 3  # after this many restoration steps...
    restoration_progress: float = 0.05  # ...infeasible once a step predicts less than this
    # fraction of decrease of the squared violation (measured: 2-3x fewer iterations on
    # infeasible structures than waiting for zero progress, at 1 in 16 feasible ones lost)


@dataclass
class _Linearization:
    """The NLP's rows at one point, split by type, and the trust box there."""

    r: np.ndarray  # SOS residuals and Jacobian
    Js: np.ndarray
    he: np.ndarray  # EQ
    Je: np.ndarray
    gg: np.ndarray  # INEQ
    Jg: np.ndarray
    dlo: np.ndarray  # step bounds: trust box intersected with the NLP's bounds
    dhi: np.ndarray
    point: int  # which accepted point of the solve (the QP cache's key for the Jacobian)

    def qp_rows(self, idx: np.ndarray, buf: _QPBuffers | None = None,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """DAQP data (A, bu, bl, sense) for the box, every EQ row and INEQ rows ``idx``;
        sense is 0 on the box and the INEQ rows (the callers set their warm start).
        With ``buf`` (dense rows): written into its arrays and returned as their leading
        parts, which are contiguous, so DAQP reads them without a copy."""
        n, ne = self.dlo.size, self.he.size
        if buf is None or sp.issparse(self.Jg):
            if sp.issparse(self.Jg):
                A = sp.vstack([self.Je, self.Jg[idx]], format="csr") if ne else self.Jg[idx]
            else:
                A = np.vstack([self.Je, self.Jg[idx]]) if ne else self.Jg[idx]
            bu = np.concatenate([self.dhi, -self.he, -self.gg[idx]])
            bl = np.concatenate([self.dlo, -self.he, np.full(idx.size, -_INF)])
            sense = np.zeros(bu.size, np.int32)
            sense[n:n + ne] = _SENSE_EQ
            return A, bu, bl, sense
        k, b = idx.size, n + ne
        A, bu, bl, sense = buf.A[:ne + k], buf.bu[:b + k], buf.bl[:b + k], buf.sense[:b + k]
        if ne:
            A[:ne] = self.Je
            np.negative(self.he, out=bu[n:b])
            bl[n:b] = bu[n:b]
        self.Jg.take(idx, axis=0, out=A[ne:], mode="clip")  # (idx is in range: 'clip' skips
        self.gg.take(idx, out=bu[b:], mode="clip")  # the copy numpy makes to check bounds)
        np.negative(bu[b:], out=bu[b:])
        bu[:n] = self.dhi
        bl[:n] = self.dlo  # (bl's INEQ part is -_INF from the start)
        sense[:n] = 0
        sense[n:b] = _SENSE_EQ
        sense[b:] = 0
        return A, bu, bl, sense


class _QPBuffers:
    """DAQP's arrays for one solve, sized for the box, every EQ row and every INEQ row,
    filled in place by :meth:`_Linearization.qp_rows` (measured at 30 objects: the
    vstack, three concatenates and the sense array cost ~25 us per QP, 23 QPs a solve).

    Why reuse is safe with :class:`_QPCache`: a DAQP model keeps pointers into the
    arrays it was set up with, and the next QP is written into them before it is
    solved; but a QP is only built right before it is solved, so the arrays hold the
    cached model's data whenever it solves: its own (a new setup) or, on a cache hit,
    the same rows of the same Jacobian (A unchanged) and bounds and sense that the
    update passes anyway."""

    def __init__(self, n: int, ne: int, ng: int) -> None:
        self.A = np.empty((ne + ng, n))
        self.bu = np.empty(n + ne + ng)
        self.bl = np.empty(n + ne + ng)
        self.bl[n + ne:] = -_INF
        self.sense = np.empty(n + ne + ng, np.int32)


class _QPCache:
    """The last DAQP workspace of a solve, so that a QP with the same Hessian, linear
    term and rows as the previous one (a second-order correction, or a rejected step's
    smaller trust box at the same point) only updates its bounds: DAQP's setup (the
    Cholesky factor of H and the rows in its metric) is ~70% of a QP here (measured
    0.2 of 0.29 ms at 30 objects; an update and solve take ~0.06-0.1 ms). The rows are
    known by the linearization point's number and their indices: the Jacobian's rows
    live in buffers reused from point to point, so the arrays' identity would not do."""

    def __init__(self, n: int, ne: int, ng: int, dense: bool = True) -> None:
        # the arrays its QPs are built in (see _QPBuffers); none for clarabel's sparse QPs
        self.buf = _QPBuffers(n, ne, ng) if dense else None
        self._triu: list[tuple[Any, Any]] = []
        self.model: Any = None
        self.H: Any = None
        self.f: Any = None
        self.point = -1
        self.rows = b""

    def solve(self, H: np.ndarray, f: np.ndarray, point: int, idx: np.ndarray, A: np.ndarray, bu: np.ndarray,
              bl: np.ndarray, sense: np.ndarray) -> tuple[Any, int, dict]:
        import daqp

        rows = idx.tobytes()
        if self.model is not None and self.H is H and self.f is f and self.point == point and self.rows == rows:
            self.model.update(bupper=bu, blower=bl, sense=sense)
        else:
            self.model = daqp.Model()
            self.model.setup(H, f, A, bu, bl, sense)
            self.H, self.f, self.point, self.rows = H, f, point, rows
        x, _, flag, info = self.model.solve()
        return x, int(flag), info

    def triu(self, H: Any) -> sp.csc_matrix:
        """:func:`_triu_csc` of ``H``, kept for the last two Hessians (restoration's fixed
        one and the current point's): building it from restoration's dense H cost ~0.6 ms
        per QP at 100 objects, 6% of a solve."""
        for key, Pc in self._triu:
            if key is H:
                return Pc
        Pc = _triu_csc(H)
        self._triu = [(H, Pc), *self._triu[:1]]
        return Pc


def _qp(H: np.ndarray, f: np.ndarray, A: Any, bu: np.ndarray, bl: np.ndarray,
        sense: np.ndarray, retry: bool = False, cache: tuple[_QPCache, int, np.ndarray] | None = None,
        ) -> tuple[np.ndarray, int, np.ndarray]:
    """min 1/2 z'Hz + f'z with bl <= (z[:nb]; A z) <= bu, nb = len(bu) - rows(A), rows
    typed by DAQP's ``sense``. Returns (z, DAQP exit flag, multipliers); a sparse ``A``
    goes to clarabel (same flags: 1 solved, 2 solved with soft rows, -1 infeasible).
    ``cache = (workspace, point, idx)``: A is rows ``idx`` of the Jacobian at linearization
    point number ``point``, and the workspace is reused when H, f, point and idx are
    those of its last QP."""
    if sp.issparse(A):
        return _qp_clarabel(H, f, A, bu, bl, sense, None if cache is None else cache[0])
    import daqp

    if cache is not None:
        x, flag, info = cache[0].solve(H, f, cache[1], cache[2], A, bu, bl, sense)
    else:
        x, _, flag, info = daqp.solve(H, f, A, bu, bl, sense)
    if flag < 0 and retry:  # DAQP reports nearly singular H (a free yaw) as infeasible: retry proximally
        x, _, flag2, info = daqp.solve(H, f, A, bu, bl, sense, eps_prox=1e-6)
        flag = flag2 if flag2 > 0 else flag
    return np.asarray(x, float), int(flag), np.asarray(info["lam"], float)


def _qp_clarabel(H: Any, f: np.ndarray, A: sp.csr_matrix, bu: np.ndarray, bl: np.ndarray,
                 sense: np.ndarray, cache: _QPCache | None = None) -> tuple[np.ndarray, int, np.ndarray]:
    import clarabel

    n, m = f.size, A.shape[0]
    nb = bu.size - m
    soft = np.flatnonzero(sense[nb:] & _SENSE_SOFT)  # a bit flag: 9 = soft + warm active
    k = soft.size
    # G = [I_nb 0; A T]: the box rows, the QP rows and a slack t per soft row (row - t
    # within bounds, cost 1/2 |t|^2), as one COO list; clarabel gets its rows as
    # [G_eq; G_up; -G_lo] (one CSC built once: stacking scipy matrices cost ~2 ms a QP)
    Ac = A.tocoo()
    gr = np.concatenate([np.arange(nb), nb + Ac.row, nb + soft])
    gc = np.concatenate([np.arange(nb), Ac.col, n + np.arange(k)])
    gv = np.concatenate([np.ones(nb), Ac.data, -np.ones(k)])
    eq = np.zeros(bu.size, bool)
    eq[nb:] = (sense[nb:] & _SENSE_EQ) == _SENSE_EQ
    up = ~eq & (bu < 0.5 * _INF)
    lo = ~eq & (bl > -0.5 * _INF)
    rows, cols, vals, b, off = [], [], [], [], 0
    for mask, sign, bound in ((eq, 1.0, bu), (up, 1.0, bu), (lo, -1.0, bl)):
        pos = np.cumsum(mask) - 1 + off
        sel = mask[gr]
        rows.append(pos[gr[sel]])
        cols.append(gc[sel])
        vals.append(sign * gv[sel])
        b.append(sign * bound[mask])
        off += int(mask.sum())
    Acl = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(off, n + k))
    # P = [triu(H) 0; 0 I_k] in CSC, the slacks' columns appended to triu(H)'s (the arrays
    # a COO -> CSC conversion of the stacked entries gives, without its sort)
    Pc = cache.triu(H) if cache is not None else _triu_csc(H)
    P = sp.csc_matrix((np.concatenate([Pc.data, np.ones(k)]), np.concatenate([Pc.indices, n + np.arange(k)]),
                       np.concatenate([Pc.indptr, Pc.indptr[-1] + np.arange(1, k + 1)])), shape=(n + k, n + k))
    q = np.concatenate([f, np.zeros(k)]) if k else f
    ne_ = int(eq.sum())
    cones = [clarabel.ZeroConeT(ne_)] if ne_ else []
    cones.append(clarabel.NonnegativeConeT(off - ne_))
    st = clarabel.DefaultSettings()
    st.verbose = False
    # an SQP step needs far less than clarabel's 1e-8 defaults (the next linearization
    # moves more than that): 40% fewer interior-point iterations at 100 objects
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = _CLARABEL_TOL
    st.tol_ktratio = 1e-5
    sol = clarabel.DefaultSolver(P, q, Acl, np.concatenate(b), cones, st).solve()
    status = str(sol.status)
    if not status.startswith(("Solved", "AlmostSolved")):
        return np.zeros(n), -1, np.zeros(bu.size)
    z = np.asarray(sol.x, float)[:n]
    dual = np.asarray(sol.z, float)
    lam = np.zeros(bu.size)
    nu = int(up.sum())
    lam[eq] = dual[:ne_]
    lam[up] += dual[ne_:ne_ + nu]
    lam[lo] -= dual[ne_ + nu:]
    lam[np.abs(lam) < 1e-8] = 0.0  # interior point: tiny duals are inactive rows
    return z, (2 if k else 1), lam


def _triu_csc(H: Any) -> sp.csc_matrix:
    """The upper triangle of ``H`` (dense or sparse) as clarabel's P takes it."""
    return sp.triu(H if sp.issparse(H) else sp.csr_matrix(H), format="coo").tocsc()


def _active_flags(lam: np.ndarray) -> np.ndarray:
    """DAQP warm-start flags from a solution's multipliers: active at the upper bound
    (lam > 0) or at the lower one (lam < 0, which needs DAQP's LOWER bit as well:
    without it a box face active at its lower side is started on the wrong side,
    and the warm start costs more active-set iterations than a cold one)."""
    flags = np.zeros(lam.size, np.int32)
    flags[lam > 0.0] = _SENSE_ACTIVE
    flags[lam < 0.0] = _SENSE_ACTIVE | _SENSE_LOWER
    return flags


@dataclass
class _Warm:
    """The active set of the last QP of one kind (step or restoration), as DAQP
    flags: ``bounds`` for the trust-box faces, ``rows`` for every INEQ row of the NLP."""

    bounds: np.ndarray
    rows: np.ndarray

    @classmethod
    def empty(cls, n: int, ng: int) -> _Warm:
        return cls(np.zeros(n, np.int32), np.zeros(ng, np.int32))

    def update(self, lam: np.ndarray, idx: np.ndarray) -> None:
        """Take the active set of a solved QP over INEQ rows ``idx`` (its EQ rows sit
        between the box and ``idx``); rows outside ``idx`` become inactive."""
        flags = _active_flags(lam)  # (one call: the EQ part between is not used)
        self.bounds = flags[:self.bounds.size]
        self.rows[:] = 0
        self.rows[idx] = flags[lam.size - idx.size:]


def _hard_qp(lin: _Linearization, H: np.ndarray, fq: np.ndarray, cache: _QPCache | None, warm: _Warm,
             idx: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
    """The step's QP with INEQ rows ``idx``, warm-started from ``warm``."""
    n, ne = lin.dlo.size, lin.he.size
    A, bu, bl, sense = lin.qp_rows(idx, None if cache is None else cache.buf)
    sense[:n] = warm.bounds
    warm.rows.take(idx, out=sense[n + ne:], mode="clip")
    return _qp(H, fq, A, bu, bl, sense, cache=None if cache is None else (cache, lin.point, idx))


def _soft_qp(lin: _Linearization, H: np.ndarray, f: np.ndarray, cache: _QPCache | None, warm: _Warm,
             idx: np.ndarray) -> tuple[np.ndarray, int, np.ndarray]:
    """Restoration's QP: the least squared violation of the soft rows ``idx`` within the
    box (``H``, tiny, only regularizes the step; ``f`` is zero), warm-started like the
    step's QP."""
    n, ne = lin.dlo.size, lin.he.size
    A, bu, bl, sense = lin.qp_rows(idx, None if cache is None else cache.buf)
    sense[:n] = warm.bounds
    sense[n:n + ne] = _SENSE_SOFT
    warm.rows.take(idx, out=sense[n + ne:], mode="clip")
    sense[n + ne:] |= _SENSE_SOFT
    return _qp(H, f, A, bu, bl, sense, retry=True, cache=None if cache is None else (cache, lin.point, idx))


def _along(t: float, r: np.ndarray, As: np.ndarray, quad: tuple[float, float, float]) -> tuple[float, np.ndarray]:
    """The restoration model at d + t s from A d - b (``r``), A s and (d'Hd, s'Hd, s'Hs):
    (its value, A (d + t s) - b)."""
    rt = r + t * As
    v = np.maximum(rt, 0.0)
    return 0.5 * (quad[0] + 2.0 * t * quad[1] + t * t * quad[2]) + 0.5 * float(v @ v), rt


def _newton_restoration(H: np.ndarray, A: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                        steps: int) -> np.ndarray:
    """min 1/2 d'Hd + 1/2 sum (A d - b)_+^2 over lo <= d <= hi (H positive definite),
    by semismooth Newton over the set V of positive rows: each step is the box QP of
    V's least squares (:func:`hybrid.komo.boxqp.box_qp`: no row enters its active set,
    so a step costs ~one factorization), then a backtracking search on the true
    objective; ``steps`` of them at most (restoration needs descent, not the exact
    minimizer). Why not DAQP's soft constraints: they minimize the violation
    lexicographically, so the constraints' curvature in H cannot enter, and at 60
    objects each soft QP changed its active set 100-250 times (3-5 ms)."""
    n = H.shape[0]
    d = np.zeros(n)
    # along a step s the objective is a quadratic plus the rows' positive parts, so
    # the backtracking search needs A s and H s once per step, not two products per trial
    r = -b  # A d - b
    dHd = 0.0
    q = 0.5 * float(np.maximum(r, 0.0) @ np.maximum(r, 0.0))
    V = r > 0.0  # rows positive at d = 0: the violated ones
    sense = np.zeros(n, np.int32)
    for _ in range(steps):
        AV = A[V]
        # H + AV'AV, its lower triangle only (what box_qp reads): BLAS's syrk, half a product
        Q = blas.dsyrk(1.0, AV.T, beta=1.0, c=H.T, lower=1)
        x, flag, lam = box_qp(Q, -(AV.T @ b[V]), lo, hi, sense)
        if flag < 0:
            break
        sense = _active_flags(lam)  # the next box QP's warm start (when it goes to DAQP)
        step = x - d
        As, Hs = A @ step, H @ step
        quad = (dHd, float(step @ (H @ d)), float(step @ Hs))  # d'Hd, s'Hd, s'Hs
        t = 1.0
        qn, rn = _along(t, r, As, quad)
        while qn > q and t > 1e-6:
            t *= 0.5
            qn, rn = _along(t, r, As, quad)
        if qn > q:
            break
        d, q, r = d + t * step, qn, rn
        dHd = quad[0] + 2.0 * t * quad[1] + t * t * quad[2]
        Vn = r > 0.0
        if t == 1.0 and np.array_equal(Vn, V):
            break  # d is this V's box minimizer and V is d's positive set: the minimizer
        V = Vn
    return d

def _screened(solve_rows: Any, warm: _Warm, idx: np.ndarray, near: np.ndarray, gg: np.ndarray, Jg: Any,
              ok: tuple[int, ...], rounds: int,
              ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, bool, np.ndarray | None]:
    """Solve with INEQ rows ``idx`` (``solve_rows(warm, idx) -> (d, flag, lam)``), adding
    the near rows whose linearization the step violates and re-solving, up to ``rounds``
    times; each solved round updates ``warm`` in place, so a re-solve starts from the
    last solution's active set. Returns (rows, d, flag, lam, complete, lg): complete is
    False when rows were still missing after the last round (or no round ran); lg is
    ``gg + Jg @ d``, every INEQ row linearized at the returned step (None when its QP
    failed or no round ran), which the caller's model decrease needs as well."""
    d, flag, lam = np.zeros(0), -1, np.zeros(0)
    for k in range(rounds):
        d, flag, lam = solve_rows(warm, idx)
        if flag not in ok:
            return idx, d, flag, lam, True, None
        warm.update(lam, idx)
        lg = gg + Jg @ d
        missed = near & (lg > 1e-9)
        missed[idx] = False
        if not missed.any():
            return idx, d, flag, lam, True, lg
        if k + 1 < rounds:  # idx stays the rows of the returned solution
            idx = np.union1d(idx, np.flatnonzero(missed))
        else:
            return idx, d, flag, lam, False, lg
    return idx, d, flag, lam, False, None


def solve_sqp(nlp: Any, x0: np.ndarray | None = None, *, tol: Tolerances = Tolerances(),  # noqa: B008
              options: SQPOptions | None = None) -> SolveResult:
    """Minimize the SOS rows of ``nlp`` subject to its EQ (=0) and INEQ (<=0) rows.

    ``nlp.bounds = (lo, hi)``, when present, is kept exactly (every step stays
    inside). Never raises for numerical trouble: NaN/Inf ends the solve with
    status ``'numerical-fault: ...'`` and ``feasible=False``.
    """
    from hybrid.komo.linsolve import _blas_controller

    # one BLAS thread: at these sizes a threaded J^T J costs 3 ms instead of 60 us when
    # the two cores are shared (measured), as in the AL solver
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _solve_sqp(nlp, x0, tol, options or SQPOptions())


def _solve_sqp(nlp: Any, x0: np.ndarray | None, tol: Tolerances, opt: SQPOptions) -> SolveResult:
    return _SQP(nlp, x0, tol, opt).solve()


class _SQP:
    """One SQP solve: its state and its steps (per iteration: the point's model, the
    step QP or a restoration step, the trial with its second-order correction, then
    acceptance, the trust box and the stopping rules)."""

    def __init__(self, nlp: Any, x0: np.ndarray | None, tol: Tolerances, opt: SQPOptions) -> None:
        self.t0 = time.perf_counter()
        self.nlp, self.tol, self.opt = nlp, tol, opt
        types = self.types = np.asarray(nlp.types, np.int8)
        x = np.array(nlp.initial() if x0 is None else x0, dtype=float).ravel()
        n = self.n = x.size
        # the rows of each type as slices where they are contiguous (views, no copies: psi's
        # SOS rows are one run), else as index arrays (psi's INEQ rows are two runs)
        self.s, self.e, self.g = self.rows = (_selector(types == SOS), _selector(types == EQ),
                                              _selector(types == INEQ))
        self.ne, self.ng = int(np.count_nonzero(types == EQ)), int(np.count_nonzero(types == INEQ))
        ab = abilities(nlp)
        bounds = ab.bounds
        self.lo = np.broadcast_to(np.asarray(bounds[0], float), (n,)) if bounds is not None else np.full(n, -np.inf)
        self.hi = np.broadcast_to(np.asarray(bounds[1], float), (n,)) if bounds is not None else np.full(n, np.inf)
        self.x = np.clip(x, self.lo, self.hi)
        self.evals = 0
        self.history: list[dict] = []
        self.large = n > opt.dense_max_dim
        # what the NLP's class declares (hybrid.komo.nlp.abilities): a wrapper that forwards
        # attributes to an inner NLP but overrides evaluate (fault injection, logging) is not
        # bypassed by the inner NLP's fast paths
        self.has_dense = ab.dense
        self.has_curv = opt.curvature and not self.large and ab.curvature
        self.curv_restore = opt.curvature and ab.curvature  # (dense C at any size)
        # two Jacobian buffers when the NLP evaluates densely: the current point's and a
        # trial's (each call names its slot; accepting a trial makes its slot current), so
        # no evaluation allocates a fresh dense J. A second-order correction reuses the
        # trial's slot: it is only tried once the trial has failed, whose J is then never
        # read. (A third slot for it made every evaluation write into the least recently
        # used buffer, 0.4 MB more to keep in cache at 30 objects; measured: the same
        # results, 1-3% faster at 40-60 objects)
        self.jbufs = (None if not self.has_dense or self.large
                      else [np.zeros((types.size, n)) for _ in range(2)])

    # --- evaluation, merits, the result

    def evaluate(self, z: np.ndarray, slot: int = 0) -> tuple[np.ndarray, Any] | None:
        """(phi, J) at z (J dense up to ``dense_max_dim`` variables, CSR above); None on NaN/Inf."""
        nlp = self.nlp
        self.evals += 1
        if self.has_dense and not self.large:  # small psi NLPs: skip the CSR round trip
            jbufs = self.jbufs
            phi, Jd = (nlp.evaluate_dense(z) if jbufs is None else nlp.evaluate_dense(z, out=jbufs[slot]))
            if not (np.isfinite(phi).all() and np.isfinite(Jd).all()):
                return None
            return np.asarray(phi, float), Jd
        phi, J = nlp.evaluate(z)
        phi = np.asarray(phi, float)
        if self.large:
            Jd = sp.csr_matrix(J)
            ok = np.isfinite(Jd.data).all()
        else:
            Jd = J.toarray() if hasattr(J, "toarray") else np.asarray(J, float)
            ok = np.isfinite(Jd).all()
        if not (ok and np.isfinite(phi).all()):
            return None
        return phi, Jd

    def l1_merit(self, p: np.ndarray) -> float:
        """f + M (sum |h| + sum max(0, g)), with the current penalty M."""
        r_ = p[self.s]
        return float(r_ @ r_) + self.M * ((float(np.abs(p[self.e]).sum()) if self.ne else 0.0)
                                          + float(np.maximum(p[self.g], 0.0).sum()))

    def sq_violation(self, p: np.ndarray) -> float:
        """Restoration's merit: sum h^2 + sum max(0, g)^2."""
        h_, v_ = p[self.e], np.maximum(p[self.g], 0.0)
        return (float(h_ @ h_) if self.ne else 0.0) + float(v_ @ v_)

    def result(self, phi: np.ndarray | None, its: int, status: str) -> SolveResult:
        if phi is None:
            sos, me, mi = float("nan"), float("inf"), float("inf")
        else:
            sos, me, mi = violations(phi, self.types)
        feasible = bool(phi is not None and me <= self.tol.eq and mi <= self.tol.ineq)
        if not feasible and not status.startswith(("numerical", "infeasible")):
            status = f"infeasible ({status})"
        return SolveResult(x=self.x, feasible=feasible, sos=sos, max_eq=me, max_ineq=mi, iterations=its,
                           outer_iterations=its, evaluations=self.evals, time_s=time.perf_counter() - self.t0,
                           status=status, history=self.history)

    # --- the solve

    def solve(self) -> SolveResult:
        opt = self.opt
        self.cur = 0  # the Jacobian buffer of the current point
        ev = self.evaluate(self.x, self.cur)
        if ev is None:
            return self.result(None, 0, "numerical-fault: NaN/Inf at the initial point")
        self.phi, self.Jd = ev
        if self.n == 0:
            return self.result(self.phi, 0, "converged")
        self.start()
        status = "max-iterations"
        its = 0
        for its in range(1, opt.max_iterations + 1):
            stop = self.iteration(its)
            if stop is not None:
                status = stop
                break
        if self.trial_fault and status != "converged":
            # the last trial step hit NaN/Inf: whatever stopped the solve, the fault did
            status = "numerical-fault: NaN/Inf in phi along every step"
        return self.result(self.phi, its, status)

    def start(self) -> None:
        """The solve's state after a finite first evaluation."""
        opt, n, ng, types = self.opt, self.n, self.ng, self.types
        self.M = opt.penalty
        self.delta = opt.trust
        self.restorations = 0
        self.trial_fault = False
        self.gi = np.flatnonzero(types == INEQ)
        self.lam_rows = np.zeros(types.size)  # the last step QP's INEQ multipliers, per NLP row
        # DAQP's workspace, reused across same-data QPs (clarabel's path: the Hessians' triangles)
        self.qcache = _QPCache(n, self.ne, ng, dense=not self.large)
        self.H_rest, self.f_rest = np.eye(n) * 1e-4, np.zeros(n)  # restoration's QP objective (fixed)
        self.step_warm = _Warm.empty(n, ng)  # active set of the last step QP: DAQP's warm start
        self.rest_warm = _Warm.empty(n, ng)  # the same for restoration QPs
        # True while the last restoration QP could not zero the linearized violation: the
        # hard QP would be infeasible as well, so skip it (saves a failed QP per step). A
        # start that is clearly infeasible begins with restoration: from the naive layout
        # of a large structure the first hard QP is nearly always infeasible, and DAQP
        # spends hundreds of active-set iterations proving it (5-11 ms at 60 objects)
        self.hopeless = opt.restore_first and max(_viol(self.phi, self.rows)[1:]) > opt.restore_first_violation
        self.f_hist: list[float] = []  # f at the last consecutive feasible accepted steps
        self.point: tuple | None = None  # per accepted point: its rows split by type, |J_g|, the QP's H and f
        self.C: np.ndarray | None = None  # the constraints' curvature in the point's H
        # (point, INEQ rows) of the last step / soft QP
        self.rows_at: list[tuple[int, Any]] = [(-1, None), (-1, None)]
        self.npoints = 0
        self.rest_model: tuple | None = None  # (point, C, H) of the Newton restoration's model
        # |J_g| and (when the INEQ rows are not one run) J_g of the current point, written
        # in place: fresh arrays of this size (1.6 MB each at 60 objects) cost page faults
        # as well as the copy, ~0.3 ms per point measured there
        self.gbuf = (None if self.large else np.empty((ng, n)),
                     None if self.large or isinstance(self.g, slice) else np.empty((ng, n)))

    def iteration(self, its: int) -> str | None:
        """One SQP iteration; the solve's status when it ends the solve, else None."""
        opt = self.opt
        self.prepare_point()
        _, r, Js, he, Je, gg, Jg, absJg, H, fq = self.point  # type: ignore[misc]
        lin = _Linearization(r, Js, he, Je, gg, Jg, np.maximum(-self.delta, self.lo - self.x),
                             np.minimum(self.delta, self.hi - self.x), self.npoints)
        reach = gg + absJg @ np.maximum(-lin.dlo, lin.dhi)
        near = reach > -opt.near_margin
        act, d, flag, lam, lin_g = self.step_qp(lin, near, H, fq)
        restoration = flag != 1
        if not restoration:
            assert lin_g is not None  # a solved step QP comes with its linearized rows
            m0, pred = self.step_model(lin, d, lam, lin_g)
            if pred <= opt.rel_decrease_tol * (1.0 + abs(m0)):
                self.history.append(_entry(its, _viol(self.phi, self.rows), self.delta, "opt"))
                return "converged"
        else:
            out = self.restoration_step(its, lin, near)
            if isinstance(out, str):
                return out
            d, m0, pred = out
        d, evn, evn_slot, ratio = self.trial(lin, H, fq, act, d, m0, pred, restoration)
        return self.advance(its, d, evn, evn_slot, ratio, restoration, float(r @ r))

    def prepare_point(self) -> None:
        """The current point's rows split by type (once per accepted point: a rejected step
        keeps them) and, unless restoration comes first, the step QP's H and f."""
        opt, n, phi, Jd = self.opt, self.n, self.phi, self.Jd
        point = self.point
        if point is None or point[0] is not phi:  # a rejected step keeps the point's data
            self.npoints += 1
            Js_, Jg_ = _take_rows(Jd, self.s), _take_rows(Jd, self.g, self.gbuf[1])
            point = (phi, phi[self.s], Js_, phi[self.e], _take_rows(Jd, self.e), phi[self.g], Jg_,
                     abs(Jg_) if self.large else np.abs(Jg_, out=self.gbuf[0]), None, None)
            self.C = None
        if point[8] is None and not self.hopeless:
            # the step QP's H and f (with the curvature), built only when that QP is solved:
            # a point that restoration reaches and leaves again without a step QP never needs
            # them (most restoration points at 30 objects; the curvature alone is ~0.1 ms)
            Js_, r_ = point[2], point[1]
            H = Js_.T @ Js_
            H *= 2.0
            if self.large:  # clarabel takes it sparse
                H = (H + sp.identity(n, format="csr") * (2.0 * opt.reg)).tocsr()
            else:
                H.reshape(-1)[::n + 1] += 2.0 * opt.reg  # the diagonal, as a view
            C = self.nlp.curvature(self.x, self.lam_rows) if self.has_curv and self.lam_rows.any() else None
            if C is not None:
                H += C
            self.C = C
            point = (*point[:8], H, 2.0 * np.asarray(Js_.T @ r_).ravel())
        self.point = point

    def step_qp(self, lin: _Linearization, near: np.ndarray, H: Any, fq: Any,
                ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray | None]:
        """The step QP over the screened rows: (rows, d, flag, multipliers, linearized INEQ
        rows at d); flag 1 only when it solved with every row it needs."""
        opt, gg, Jg = self.opt, lin.gg, lin.Jg
        # screening: start with the rows close to active (or active before) and add any
        # other near row the step's linearization violates, re-solving (rarely needed)
        # (after a rejected step, at the same point in a smaller box: the last QP's rows,
        # a superset of the near ones, since no row can reach zero in the smaller box that
        # could not in the larger; the extra rows are inactive, and DAQP's workspace is
        # reused with new bounds only, ~0.06 instead of ~0.3 ms a QP at 30 objects)
        if self.rows_at[0][0] == self.npoints:
            act = self.rows_at[0][1]
        else:
            act = ((near & ((gg > -opt.screen) | (self.step_warm.rows != 0))).nonzero()[0] if opt.screen
                   else near.nonzero()[0])
        act, d, flag, lam, complete, lin_g = _screened(
            partial(_hard_qp, lin, H, fq, self.qcache), self.step_warm, act, near, gg, Jg, (1,),
            0 if self.hopeless else 4)
        self.rows_at[0] = (self.npoints, act)
        if not complete:
            flag = -1  # still missing rows (or hopeless): treat like an infeasible linearization
        if flag == 1 and self.has_curv:
            self.lam_rows[:] = 0.0
            self.lam_rows[self.gi[act]] = lam[lam.size - act.size:]
        return act, d, flag, lam, lin_g

    def step_model(self, lin: _Linearization, d: np.ndarray, lam: np.ndarray,
                   lin_g: np.ndarray) -> tuple[float, float]:
        """(merit now, the model's predicted merit decrease) of a solved step QP, with the
        penalty raised above its multipliers first (so the step descends the merit)."""
        self.hopeless = False
        if lam.size > self.n:  # l1 penalty above the multipliers: the step descends the merit
            self.M = max(self.M, 2.0 * float(np.abs(lam[self.n:]).max()))
        m0 = self.l1_merit(self.phi)
        lr = lin.r + lin.Js @ d
        C = self.C
        quad = 0.5 * float(d @ (C @ d)) if C is not None else 0.0
        pred = m0 - float(lr @ lr) - quad - self.M * (float(np.abs(lin.he + lin.Je @ d).sum())
                                                      + float(np.maximum(lin_g, 0.0).sum()))
        return m0, pred

    def restoration_step(self, its: int, lin: _Linearization, near: np.ndarray,
                         ) -> tuple[np.ndarray, float, float] | str:
        """A step toward feasibility: (d, squared violation now, its predicted decrease),
        or the solve's status when restoration failed or stalled."""
        opt, n, gg, Jg = self.opt, self.n, lin.gg, lin.Jg
        # restoration: the least squared violation of the linearized rows within the
        # box (DAQP soft constraints; the tiny H only regularizes the step)
        self.restorations += 1
        # every near row, unscreened (one larger QP is cheaper than re-solves), unless
        # there are many: then screened like the hard QP
        Cr = None  # the curvature in the restoration model (Newton restoration)
        if n > opt.newton_restoration_dim and self.ne == 0:  # (its model has no EQ rows: those keep the soft QP)
            # the model of sum max(0, g)^2 / 2 with the rows' curvature weighted by
            # their violation: min 1/2 d'(C + reg) d + 1/2 sum (g + J d)_+^2 in the box
            ract = near.nonzero()[0]
            if self.rest_model is None or self.rest_model[0] != self.npoints:  # once per point: a
                Cr = None  # rejected step retries at the same x with a smaller box only
                if self.curv_restore and (gg > 0.0).any():
                    w = np.zeros(self.types.size)
                    w[self.gi] = np.maximum(gg, 0.0)
                    Cr = self.nlp.curvature(self.x, w)
                Hr = (Cr.copy() if Cr is not None else np.zeros((n, n)))
                Hr.reshape(-1)[::n + 1] += 1e-4
                self.rest_model = (self.npoints, Cr, Hr)
            _, Cr, Hr = self.rest_model
            Ar = Jg[ract]
            Ar = Ar.toarray() if sp.issparse(Ar) else Ar  # type: ignore[attr-defined]
            d = _newton_restoration(Hr, Ar, -gg[ract], lin.dlo, lin.dhi, opt.newton_restoration_steps)
            lin_g, flag = gg + np.asarray(Jg @ d).ravel(), 2
        else:
            many = int(near.sum()) > opt.restoration_screen_rows * n
            if self.rows_at[1][0] == self.npoints:  # a rejected step: the last QP's rows (see step_qp)
                ract = self.rows_at[1][1]
            else:
                ract = (near & (gg > -opt.screen)).nonzero()[0] if many else near.nonzero()[0]
            ract, d, flag, _, _, lin_g = _screened(partial(_soft_qp, lin, self.H_rest, self.f_rest, self.qcache),
                                                   self.rest_warm, ract, near, gg, Jg, (1, 2), 4 if many else 1)
            self.rows_at[1] = (self.npoints, ract)
        if flag not in (1, 2):
            return f"numerical-fault: restoration QP failed (DAQP exit flag {flag})"
        m0 = self.sq_violation(self.phi)
        le = lin.he + lin.Je @ d
        lg = np.maximum(lin_g, 0.0)
        left = float(le @ le) + float(lg @ lg)
        # the model's decrease of sum max(0, g)^2 (with its curvature term, when used)
        pred = m0 - left - (float(d @ (Cr @ d)) if Cr is not None else 0.0)
        # the restoration QP could not zero the linearized violation (the soft QP exactly;
        # the Newton steps, whose curvature term keeps a residual, within newton_switch)
        self.hopeless = left > (opt.newton_switch if Cr is not None else 1e-3) * m0 + 1e-10
        if m0 <= 1e-16 or pred <= 1e-9 * m0 or (
                self.restorations > opt.restoration_patience and pred < opt.restoration_progress * m0):
            self.history.append(_entry(its, _viol(self.phi, self.rows), self.delta, "restore"))
            return "infeasible (restoration stalled)"
        return d, m0, pred

    def trial(self, lin: _Linearization, H: Any, fq: Any, act: np.ndarray, d: np.ndarray, m0: float,
              pred: float, restoration: bool) -> tuple[np.ndarray, Any, int, float]:
        """Evaluate x + d (with one second-order correction of a failing step): (the step,
        its evaluation or None, the Jacobian slot it used, actual / predicted decrease)."""
        opt, e, g = self.opt, self.e, self.g
        evn_slot = 1 - self.cur
        evn = self.evaluate(self.x + d, evn_slot)
        self.trial_fault = evn is None  # a NaN/Inf trial is rejected like a bad step
        if evn is None:
            return d, evn, evn_slot, -1.0
        pn = evn[0]
        mn = self.sq_violation(pn) if restoration else self.l1_merit(pn)
        ratio = (m0 - mn) / pred
        if not restoration and ratio <= opt.accept and opt.second_order:
            # second-order correction (Nocedal & Wright 18.3): the step failed on the
            # constraints' curvature, so re-solve with the rows' values at the trial
            # point, shifted back by the linear part, and try the corrected step
            # (warm-started from the step's own active set)
            Je, Jg = lin.Je, lin.Jg
            lin2 = _Linearization(lin.r, lin.Js, pn[e] - Je @ d, Je, pn[g] - Jg @ d, Jg, lin.dlo, lin.dhi,
                                  self.npoints)
            d2, flag2, _ = _hard_qp(lin2, H, fq, self.qcache, self.step_warm, act)
            if flag2 == 1:
                ev2 = self.evaluate(self.x + d2, evn_slot)  # (the failed trial's J is not read again)
                if ev2 is not None:
                    m2 = self.l1_merit(ev2[0])
                    if (m0 - m2) / pred > opt.accept:
                        d, evn, ratio = d2, ev2, (m0 - m2) / pred
        return d, evn, evn_slot, ratio

    def advance(self, its: int, d: np.ndarray, evn: Any, evn_slot: int, ratio: float, restoration: bool,
                f_prev: float) -> str | None:
        """Accept or reject the trial, resize the trust box, and apply the stopping rules
        (``f_prev``: f at the point the step left)."""
        opt = self.opt
        dn = float(np.abs(d).max())
        accepted = ratio > opt.accept
        if accepted:
            self.x = self.x + d
            self.phi, self.Jd = evn
            self.cur = evn_slot
            if ratio > opt.expand and dn > 0.9 * self.delta:
                self.delta = min(2.0 * self.delta, opt.trust_max)
        if ratio < 0.25:
            self.delta = min(self.delta, opt.shrink * dn)
        viol = _viol(self.phi, self.rows)
        self.history.append(_entry(its, viol, self.delta, "restore" if restoration else "opt"))
        if accepted and not restoration and dn < opt.step_tol:
            return "converged"
        if accepted and not restoration and opt.good_enough_violation > 0.0:
            # feasible with margin and the cost settled: what remains is polishing the
            # last 1e-4 of violation, which shrinks ~2x per step (measured: a third of all
            # iterations on random tower rollouts) and moves f by less than f_tol
            f_now, me, mi = viol
            feasible_now = max(me, mi) <= opt.good_enough_violation
            if feasible_now:
                self.f_hist.append(f_now)
            else:
                self.f_hist.clear()
            w, f_hist = opt.f_window, self.f_hist
            if feasible_now and (abs(f_prev - f_now) <= opt.f_tol * (1.0 + f_now) or (
                    len(f_hist) > w and f_hist[-1 - w] - f_now <= opt.f_window_tol * (1.0 + f_now))):
                return "converged"  # settled, or creeping along a flat valley
        if self.delta < opt.trust_min:
            return "trust region collapsed"
        return None


def _viol(phi: np.ndarray, rows: tuple[Any, Any, Any]) -> tuple[float, float, float]:
    """:func:`hybrid.komo.nlp.violations` with the rows of each type found once per solve
    (:func:`_selector`)."""
    s, e, g = rows
    r, h, v = phi[s], phi[e], phi[g]
    return (float(r @ r), float(np.abs(h).max()) if h.size else 0.0,
            float(max(0.0, v.max())) if v.size else 0.0)


def _entry(it: int, viol: tuple[float, float, float], delta: float, mode: str) -> dict:
    sos, me, mi = viol
    return {"outer": it, "inner": 1, "sos": sos, "max_eq": me, "max_ineq": mi, "trust": delta,
            "mode": mode}


def _selector(mask: np.ndarray) -> slice | np.ndarray:
    """The rows of ``mask``: a slice when they are one contiguous run (then ``phi[sel]``
    and ``J[sel]`` are views, no copy), else their indices (a copy in one gather, where a
    boolean mask would first find the indices every time)."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return slice(0, 0)
    if idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _take_rows(J: Any, sel: slice | np.ndarray, out: np.ndarray | None = None) -> Any:
    """Rows ``sel`` (:func:`_selector`) of a dense or sparse Jacobian; dense rows by index
    are written into ``out`` when given."""
    if isinstance(sel, slice) or sp.issparse(J):
        return J[sel]
    if out is None:
        return J.take(sel, axis=0)
    return J.take(sel, axis=0, out=out, mode="clip")  # ('clip' skips numpy's bounds copy)

