"""Augmented-Lagrangian Gauss-Newton solver for any :class:`~hybrid.komo.nlp.NLP`.

Why this shape: with the PHR form of the augmented Lagrangian every term is a
square, so the inner problem is a plain sum of squares

    A(x) = sum_sos phi^2 + rho sum_eq (h + lam/2rho)^2 + rho sum_ineq max(0, g + lam/2rho)^2

and Gauss-Newton applies unchanged: stack the residuals with row weights
(1, sqrt(rho), sqrt(rho)*active) and solve (Jw^T Jw + damping I) dx = -Jw^T r.
For KOMO that matrix is banded, which :mod:`hybrid.komo.linsolve` exploits.
A is C^1 (the max(0, .) kink is squared away), so an Armijo line search on A
is sound. Multipliers follow the usual updates lam_h += 2 rho h and
lam_g = max(0, lam_g + 2 rho g); rho grows when violations stall.

The weakness of that model: an INEQ row inactive at x (weight 0) is invisible to
the step, which then overshoots into it (joint limits, collision slots) and is
rejected. ``ineq_activation`` re-solves once with the rows the linearization says
the step would violate counted as active, and ``max_step`` damps a step that
leaves the region where the linearization holds before paying an evaluation for
it; both are off by default (level 1 keeps its behaviour) and on for keyframes.

Never raises for numerical trouble: NaN/Inf in phi or J ends the solve with
status ``'numerical-fault: ...'`` and ``feasible=False``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from hybrid.komo.linsolve import (
    SolveFailed,
    StructureCache,
    _blas_controller,
    solve_banded_normal,
    solve_dense,
    solve_spd,
)
from hybrid.komo.nlp import EQ, INEQ, NLP, SolveResult, Tolerances, violations


@dataclass
class SolverOptions:
    """Knobs of :func:`solve`; defaults suit both tiny level-1 NLPs and 1000-step paths."""

    max_outer: int = 30
    max_inner: int = 400  # Gauss-Newton iterations summed over all outer iterations
    max_inner_per_outer: int = 60
    rho: float = 10.0  # initial AL penalty
    rho_factor: float = 10.0
    rho_max: float = 1e8
    constraint_tol: float = 1e-5  # outer loop stops once violations are below this
    step_tol: float = 1e-7  # inner loop stops when max|dx| falls below this (final outer loops)
    step_tol_first: float = 1e-3  # ...and below this in the first outer loop, tightening x0.1 per loop
    rel_decrease_tol: float = 1e-12
    rel_decrease_factor: float = 0.1  # inner loop also stops when A drops by less than this * step_tol (relative)
    sos_rel_tol: float = 1e-6  # feasible and the cost moved less than this (relative) in an outer loop: done
    damping: float = 1e-3  # Levenberg damping, adapted per step
    damping_min: float = 1e-10
    damping_max: float = 1e10
    step_control: str = "linesearch"  # or 'lm' (gain-ratio damping, one evaluation per step)
    lm_accept: float = 1e-4  # accept a step when actual/predicted decrease exceeds this
    max_rejects: int = 12  # consecutive rejected LM steps before the inner loop gives up
    armijo: float = 1e-4
    max_backtracks: int = 4  # then damp x10 and re-solve
    dense_max_dim: int = 300
    linear_solver: str | None = None  # force 'dense' | 'banded' | 'sparse' (default: by structure)
    max_step: float | None = None  # raise the damping until max|dx| <= this before evaluating (None: off)
    # options for NLPs that declare a ``kind`` (KOMO problems: 'keyframes' / 'path'), so
    # one options object can carry settings tuned per problem shape; empty: none
    by_kind: dict[str, SolverOptions] = field(default_factory=dict)
    ineq_activation: int = 0  # rounds of activating INEQ rows the step would violate (0: off)
    # line search: after a step cut below 1/4 (damping raised), keep the damping through the
    # next full step instead of lowering it at once (breaks a 2-cycle of full / 1% steps)
    damping_hysteresis: bool = False


def _finite_jac(J: sp.csr_matrix) -> bool:
    return bool(np.isfinite(J.data).all())


class _Bounded:
    """Adds box bounds ``nlp.bounds = (lo, hi)`` as INEQ rows (lo - x <= 0, x - hi <= 0)."""

    def __init__(self, nlp: Any, lo: np.ndarray, hi: np.ndarray):
        self.nlp = nlp
        n = nlp.dim
        lo = np.broadcast_to(np.asarray(lo, float), (n,))
        hi = np.broadcast_to(np.asarray(hi, float), (n,))
        self.ilo = np.flatnonzero(np.isfinite(lo))
        self.ihi = np.flatnonzero(np.isfinite(hi))
        self.lo, self.hi = lo[self.ilo], hi[self.ihi]
        m = self.ilo.size + self.ihi.size
        rows = np.arange(m)
        cols = np.concatenate([self.ilo, self.ihi])
        vals = np.concatenate([-np.ones(self.ilo.size), np.ones(self.ihi.size)])
        self.B = sp.csr_matrix((vals, (rows, cols)), shape=(m, n))
        self.types = np.concatenate([np.asarray(nlp.types, np.int8), np.full(m, INEQ, np.int8)])
        self.dim = n
        self.n_orig = len(nlp.types)

    def evaluate(self, x: np.ndarray):
        phi, J = self.nlp.evaluate(x)
        b = np.concatenate([self.lo - x[self.ilo], x[self.ihi] - self.hi])
        return np.concatenate([phi, b]), sp.vstack([J, self.B], format="csr")


def solve(
    nlp: NLP,
    x0: np.ndarray | None = None,
    *,
    tol: Tolerances = Tolerances(),  # noqa: B008 - the contract's signature; never mutated
    options: SolverOptions | None = None,
    observer: Callable[[dict], None] | None = None,
) -> SolveResult:
    """Minimize the SOS rows of ``nlp`` subject to its EQ (=0) and INEQ (<=0) rows.

    ``nlp.bounds``, when present as ``(lo, hi)``, is enforced as extra INEQ rows
    (reported in ``max_ineq``). ``observer(event)`` is called once per outer
    iteration with the history entry (for loggers; it must not modify anything).
    """
    opt = options or SolverOptions()
    opt = opt.by_kind.get(getattr(nlp, "kind", None) or "", opt)
    if opt.step_control not in ("linesearch", "lm"):
        raise ValueError(f"step_control must be 'linesearch' or 'lm', got {opt.step_control!r}")
    # the whole solve runs with one BLAS thread: besides the factorization, every dot
    # product of a 40k-row residual otherwise wakes OpenBLAS threads that fight over two
    # shared cores (measured: 60 ms of a path iteration's 70 went there under load)
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _solve(nlp, x0, tol, opt, observer)


def _solve(nlp: Any, x0: np.ndarray | None, tol: Tolerances, opt: SolverOptions,
           observer: Callable[[dict], None] | None) -> SolveResult:
    t0 = time.perf_counter()
    bounds = getattr(nlp, "bounds", None)
    prob: Any = _Bounded(nlp, *bounds) if bounds is not None else nlp
    types = np.asarray(prob.types, dtype=np.int8)
    x = np.array(nlp.initial() if x0 is None else x0, dtype=float).ravel()
    n = x.size
    is_eq = types == EQ
    is_in = types == INEQ
    has_con = bool(is_eq.any() or is_in.any())
    lam = np.zeros(types.size)
    rho = opt.rho
    cache = StructureCache(dense_max_dim=opt.dense_max_dim, force=opt.linear_solver)
    block = getattr(prob, "block_size", None)  # KOMO: the slice size, for batched J^T J blocks
    state = {"evals": 0}
    history: list[dict] = []

    def fault(msg: str, phi=None, its=0, outer=0) -> SolveResult:
        if phi is not None and np.all(np.isfinite(phi)):
            s, me, mi = violations(phi, types)
        else:
            s, me, mi = float("nan"), float("inf"), float("inf")
        return SolveResult(
            x=x, feasible=False, sos=s, max_eq=me, max_ineq=mi, iterations=its,
            outer_iterations=outer, evaluations=state["evals"],
            time_s=time.perf_counter() - t0, status=f"numerical-fault: {msg}", history=history,
        )

    def evaluate(z: np.ndarray):
        state["evals"] += 1
        phi, J = prob.evaluate(z)
        phi = np.asarray(phi, dtype=float)
        if not sp.isspmatrix_csr(J):
            J = sp.csr_matrix(J)
        return phi, J

    ones = np.ones(types.size)
    con = (is_eq | is_in).astype(float)  # 1 on constraint rows

    entry_rows: list = [None, None]  # (indptr it was built for, row of every stored entry)

    def scaled(J: sp.csr_matrix, w: np.ndarray) -> sp.csr_matrix:
        """diag(w) J on J's pattern (the row index of each entry cached per pattern)."""
        if entry_rows[0] is not J.indptr:
            entry_rows[0] = J.indptr
            entry_rows[1] = np.repeat(np.arange(J.shape[0]), np.diff(J.indptr))
        return sp.csr_matrix((J.data * w[entry_rows[1]], J.indices, J.indptr), shape=J.shape)

    def activate_ineq(dx, phi, w, J, Jd, g, step, grad):
        """Re-solve with the inactive INEQ rows that the linear model says the step
        would violate (z + J dx > 0) counted as active: the plain AL Gauss-Newton
        model ignores them and then overshoots into them. Keeps the new step only
        while it stays a descent direction of the true merit A."""
        z = phi + lam * (0.5 / rho)
        wa = w
        sr = np.sqrt(rho)
        for _ in range(opt.ineq_activation):
            zl = z + (Jd @ dx if Jd is not None else J @ dx)
            new = is_in & (wa == 0.0) & (zl > 0.0)
            if not new.any():
                break
            wa = wa.copy()
            wa[new] = sr
            dx2 = step(wa, grad(wa, wa * z))
            if dx2 is None or float(g @ dx2) >= 0.0:
                break
            dx = dx2
        return dx

    def weights(phi: np.ndarray):
        """Shifted residuals r and row weights w so that A = r @ r, Jw = diag(w) J."""
        if not has_con:
            return phi, ones
        z = phi + lam * (0.5 / rho)  # lam is 0 on SOS rows
        w = 1.0 + (np.sqrt(rho) - 1.0) * con
        w[is_in & (z <= 0.0)] = 0.0
        return w * z, w

    try:
        phi, J = evaluate(x)
    except FloatingPointError as e:
        return fault(f"evaluation raised {e}")
    if not np.all(np.isfinite(phi)):
        return fault("NaN/Inf in phi at the initial point", phi)
    if not _finite_jac(J):
        return fault("NaN/Inf in the Jacobian at the initial point", phi)
    if J.shape != (types.size, n):
        raise ValueError(f"Jacobian shape {J.shape} does not match ({types.size}, {n})")

    # Levenberg damping relative to the problem's curvature scale (max column norm^2 of J)
    damping = opt.damping * max(1.0, float(np.bincount(J.indices, J.data**2, minlength=n).max()) if J.nnz else 1.0)
    total_inner = 0
    status = "max-outer-iterations"
    prev_viol = np.inf
    prev_sos = np.inf
    stall = 0
    outer = 0
    nu, rejects = 2.0, 0
    short_before = False  # the last accepted line-search step was cut below 1/4
    for outer in range(1, opt.max_outer + 1):
        r, w = weights(phi)
        A = float(r @ r)
        inner = 0
        inner_status = "max-inner"
        step_tol = max(opt.step_tol, opt.step_tol_first * 0.1 ** (outer - 1)) if has_con else opt.step_tol
        while inner < opt.max_inner_per_outer and total_inner < opt.max_inner:
            inner += 1
            total_inner += 1
            method = cache.choose(J)
            gram = cache.banded_gram(J, block) if method == "banded" else None
            if gram is not None:  # small banded NLPs (keyframes): J^T J from cached entry pairs
                Jw = None
                JT = J.T
                prods = gram.products(J.data)
            elif method == "dense":  # small NLPs (level 1): plain numpy, no sparse-matrix overhead
                Jd = J.toarray()
                Jw = Jd * w[:, None] if has_con else Jd
            elif has_con:  # scale rows in place of a sparse product: the pattern stays fixed
                Jw = scaled(J, w)
            else:
                Jw = J

            def weighted_jac(wv):
                if wv is w:
                    return Jw
                return Jd * wv[:, None] if method == "dense" else scaled(J, wv)

            def grad(wv, res):
                """(diag(wv) J)^T res."""
                return JT @ (wv * res) if gram is not None else weighted_jac(wv).T @ res

            g = grad(w, r)  # half the gradient of A

            def step(wv, g_):
                nonlocal damping
                while True:
                    try:
                        if gram is not None:
                            return solve_banded_normal(gram.weighted(prods, wv), -g_, damping)
                        if method == "dense":
                            return solve_dense(weighted_jac(wv), -g_, damping)
                        return solve_spd(method, weighted_jac(wv), -g_, damping, cache.bandwidth,
                                         limit_threads=False)
                    except SolveFailed:
                        damping *= 10.0
                        if damping > opt.damping_max:
                            return None

            dx = step(w, g)
            if dx is None:
                return fault("normal matrix not positive definite", phi, total_inner, outer)
            if opt.ineq_activation and has_con:
                dx = activate_ineq(dx, phi, w, J, Jd if method == "dense" else None, g, step, grad)
            # a Gauss-Newton step far beyond where the linearization holds is rejected anyway:
            # damp and re-solve (a linear solve) rather than spend an evaluation on it
            while opt.max_step is not None and n and (big := float(np.max(np.abs(dx)))) > opt.max_step:
                damping *= min(max(2.0, 1.5 * big / opt.max_step), 100.0)  # |dx| ~ 1/damping once damped
                if damping > opt.damping_max:
                    return fault("normal matrix not positive definite", phi, total_inner, outer)
                dx = step(w, g)
                if dx is None:
                    return fault("normal matrix not positive definite", phi, total_inner, outer)
                if opt.ineq_activation and has_con:
                    dx = activate_ineq(dx, phi, w, J, Jd if method == "dense" else None, g, step, grad)
            slope = 2.0 * float(g @ dx)  # directional derivative of A (< 0)
            alpha = 1.0
            accepted = False
            if opt.step_control == "lm":
                # Levenberg-Marquardt (Nielsen): one evaluation per step, damping from the gain
                # ratio of actual to predicted decrease. Measured on the tower: plain, about as
                # many evaluations as the line search on keyframes, 1.6x more on full paths;
                # with ineq_activation and max_step, 2-3x fewer on keyframes (KEYFRAME_OPTIONS).
                if opt.ineq_activation and has_con:
                    # the decrease the piecewise model predicts: INEQ rows count only where
                    # the linearization leaves them violated (the step may have activated some)
                    zl = phi + lam * (0.5 / rho) + ((Jd @ dx) if method == "dense" else (J @ dx))
                    zl[is_in] = np.maximum(zl[is_in], 0.0)
                    wl = 1.0 + (np.sqrt(rho) - 1.0) * con
                    ml = wl * zl
                    pred = A - float(ml @ ml)
                else:
                    Jdx = Jw @ dx if Jw is not None else w * (J @ dx)
                    pred = -(slope + float(Jdx @ Jdx))
                xn = x + dx
                if pred <= 0.0 and opt.ineq_activation:  # the model promises nothing: no evaluation
                    phin, gain = phi, -1.0
                else:
                    phin, Jn = evaluate(xn)
                if np.all(np.isfinite(phin)) and phin is not phi:
                    rn, wn = weights(phin)
                    An = float(rn @ rn)
                    gain = (A - An) / pred if pred > 0 else -1.0
                    accepted = gain > opt.lm_accept
                if accepted:
                    damping = max(damping * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), opt.damping_min)
                    nu = 2.0
                else:
                    damping = min(damping * nu, opt.damping_max)
                    nu *= 2.0
                    rejects += 1
                    if damping >= opt.damping_max or np.max(np.abs(dx)) < step_tol or rejects > opt.max_rejects:
                        if not np.all(np.isfinite(phin)):
                            return fault("NaN/Inf in phi along every step", phi, total_inner, outer)
                        inner_status = "line-search"
                        break
                    continue
                rejects = 0
            else:
                for _ in range(opt.max_backtracks):
                    xn = x + alpha * dx
                    phin, Jn = evaluate(xn)
                    if np.all(np.isfinite(phin)):
                        rn, wn = weights(phin)
                        An = float(rn @ rn)
                        if An <= A + opt.armijo * alpha * slope:
                            accepted = True
                            break
                        # minimizer of the quadratic through A(0), A'(0) and A(alpha), kept in [0.1, 0.5] alpha
                        curv = An - A - alpha * slope
                        frac = -slope * alpha / (2.0 * curv) if curv > 0 else 0.5
                        alpha *= min(0.5, max(0.1, frac))
                    else:
                        alpha *= 0.1
                if not accepted:
                    # a step that needs this much shortening means the GN model is poor here:
                    # damp harder and re-solve (cheap) instead of evaluating ever shorter steps
                    if not np.all(np.isfinite(phin)) and damping >= opt.damping_max:
                        return fault("NaN/Inf in phi along every step", phi, total_inner, outer)
                    damping = min(damping * 10.0, opt.damping_max)
                    inner_status = "line-search"
                    if np.max(np.abs(dx)) * alpha < step_tol or damping >= opt.damping_max:
                        break
                    continue
                if alpha == 1.0:
                    # with hysteresis: not straight back to a damping whose step just failed
                    if not (opt.damping_hysteresis and short_before):
                        damping = max(damping / 3.0, opt.damping_min)
                elif alpha < 0.25:
                    damping = min(damping * 3.0, opt.damping_max)
                short_before = alpha < 0.25
            if not _finite_jac(Jn):
                x = xn
                return fault("NaN/Inf in the Jacobian", phin, total_inner, outer)
            step = float(np.max(np.abs(alpha * dx))) if n else 0.0
            dec = A - An
            x, phi, J, r, w, A = xn, phin, Jn, rn, wn, An
            if step < step_tol or dec <= max(opt.rel_decrease_tol, opt.rel_decrease_factor * step_tol) * max(A, 1e-300):
                inner_status = "converged"
                break
        s, me, mi = violations(phi, types)
        viol = max(me, mi)
        entry = {
            "outer": outer, "inner": inner, "sos": s, "max_eq": me, "max_ineq": mi,
            "rho": rho, "damping": damping, "inner_status": inner_status,
            "time_s": time.perf_counter() - t0,
        }
        history.append(entry)
        if observer is not None:
            observer(dict(entry))
        if not has_con:
            status = "converged" if inner_status == "converged" else inner_status
            break
        if viol <= opt.constraint_tol and (
            inner_status == "line-search"
            or (inner_status == "converged" and (step_tol <= opt.step_tol or abs(s - prev_sos) <= opt.sos_rel_tol * max(s, 1e-12)))
        ):  # a failed line search at a feasible point: no further decrease is attainable
            status = "converged"
            break
        if total_inner >= opt.max_inner:
            status = "max-iterations"
            break
        # multiplier updates (rai / PHR): lam_h += 2 rho h, lam_g = max(0, lam_g + 2 rho g)
        lam[is_eq] += 2.0 * rho * phi[is_eq]
        lam[is_in] = np.maximum(0.0, lam[is_in] + 2.0 * rho * phi[is_in])
        if viol > 0.25 * prev_viol and viol > opt.constraint_tol:
            if rho >= opt.rho_max:
                stall += 1
                if stall >= 3:
                    status = "stalled (constraints not satisfiable?)"
                    break
            rho = min(rho * opt.rho_factor, opt.rho_max)
        prev_viol = min(prev_viol, viol)
        prev_sos = s

    s, me, mi = violations(phi, types)
    feasible = bool(me <= tol.eq and mi <= tol.ineq)
    if not feasible and status == "converged":
        status = "infeasible"
    elif not feasible and not status.startswith("numerical"):
        status = f"infeasible ({status})"
    return SolveResult(
        x=x, feasible=feasible, sos=s, max_eq=me, max_ineq=mi, iterations=total_inner,
        outer_iterations=outer, evaluations=state["evals"], time_s=time.perf_counter() - t0,
        status=status, history=history,
    )
