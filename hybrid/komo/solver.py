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
from dataclasses import dataclass
from typing import Any, NamedTuple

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
from hybrid.komo.nlp import EQ, INEQ, NLP, SolveResult, Tolerances, abilities, violations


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
    if opt.step_control not in ("linesearch", "lm"):
        raise ValueError(f"step_control must be 'linesearch' or 'lm', got {opt.step_control!r}")
    # the whole solve runs with one BLAS thread: besides the factorization, every dot
    # product of a 40k-row residual otherwise wakes OpenBLAS threads that fight over two
    # shared cores (measured: 60 ms of a path iteration's 70 went there under load)
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _solve(nlp, x0, tol, opt, observer)


def _solve(nlp: Any, x0: np.ndarray | None, tol: Tolerances, opt: SolverOptions,
           observer: Callable[[dict], None] | None) -> SolveResult:
    al = _AL(nlp, x0, tol, opt, observer)
    try:
        return al.run()
    except _Fault as f:
        return al.fault_result(f)


class _Fault(Exception):
    """A numerical fault that ends the solve (reported, never raised to the caller)."""

    def __init__(self, msg: str, phi: np.ndarray | None = None) -> None:
        super().__init__(msg)
        self.msg, self.phi = msg, phi


class _Trial(NamedTuple):
    """An accepted trial point and its weighted residuals."""

    x: np.ndarray
    phi: np.ndarray
    J: Any
    r: np.ndarray
    w: np.ndarray
    A: float


class _Model:
    """The weighted Gauss-Newton model at the current point: J in the form the linear
    solver wants (banded entry products, dense, or row-scaled sparse)."""

    def __init__(self, al: _AL, J: sp.csr_matrix, w: np.ndarray) -> None:
        self.J, self.w = J, w
        self.method = al.cache.choose(J)
        self.gram = al.cache.banded_gram(J, al.block) if self.method == "banded" else None
        self.Jd: np.ndarray | None = None
        if self.gram is not None:  # small banded NLPs (keyframes): J^T J from cached entry pairs
            self.Jw = None
            self.JT = J.T
            self.prods = self.gram.products(J.data)
        elif self.method == "dense":  # small NLPs (level 1): plain numpy, no sparse-matrix overhead
            self.Jd = J.toarray()
            self.Jw = self.Jd * w[:, None] if al.has_con else self.Jd
        elif al.has_con:  # scale rows in place of a sparse product: the pattern stays fixed
            self.Jw = al.scaled(J, w)
        else:
            self.Jw = J
        self._al = al

    def weighted_jac(self, wv: np.ndarray) -> Any:
        if wv is self.w:
            return self.Jw
        return self.Jd * wv[:, None] if self.method == "dense" else self._al.scaled(self.J, wv)

    def grad(self, wv: np.ndarray, res: np.ndarray) -> np.ndarray:
        """(diag(wv) J)^T res."""
        return self.JT @ (wv * res) if self.gram is not None else self.weighted_jac(wv).T @ res

    def J_dx(self, dx: np.ndarray) -> np.ndarray:
        """J dx (dense when the model is)."""
        return self.Jd @ dx if self.method == "dense" else self.J @ dx


class _AL:
    """One augmented-Lagrangian solve: its state and its steps (outer loop: multipliers
    and penalty; inner loop: damped Gauss-Newton steps, by line search or gain ratio)."""

    def __init__(self, nlp: Any, x0: np.ndarray | None, tol: Tolerances, opt: SolverOptions,
                 observer: Callable[[dict], None] | None) -> None:
        self.t0 = time.perf_counter()
        self.tol, self.opt, self.observer = tol, opt, observer
        ab = abilities(nlp)
        self.prob: Any = _Bounded(nlp, *ab.bounds) if ab.bounds is not None else nlp
        types = self.types = np.asarray(self.prob.types, dtype=np.int8)
        self.x = np.array(nlp.initial() if x0 is None else x0, dtype=float).ravel()
        self.n = self.x.size
        self.is_eq = types == EQ
        self.is_in = types == INEQ
        self.has_con = bool(self.is_eq.any() or self.is_in.any())
        self.lam = np.zeros(types.size)
        self.rho = opt.rho
        self.cache = StructureCache(dense_max_dim=opt.dense_max_dim, force=opt.linear_solver)
        # KOMO: the slice size, for batched J^T J blocks (the bounds' rows have no slices)
        self.block = ab.block_size if ab.bounds is None else None
        self.evals = 0
        self.history: list[dict] = []
        self.ones = np.ones(types.size)
        self.con = (self.is_eq | self.is_in).astype(float)  # 1 on constraint rows
        self._entry_rows: list = [None, None]  # (indptr it was built for, row of every stored entry)
        self.total_inner = 0
        self.outer = 0
        self.damping = opt.damping
        self.nu, self.rejects = 2.0, 0
        self.short_before = False  # the last accepted line-search step was cut below 1/4

    # --- evaluation and the model's pieces

    def evaluate(self, z: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        self.evals += 1
        phi, J = self.prob.evaluate(z)
        phi = np.asarray(phi, dtype=float)
        if not sp.isspmatrix_csr(J):
            J = sp.csr_matrix(J)
        return phi, J

    def scaled(self, J: sp.csr_matrix, w: np.ndarray) -> sp.csr_matrix:
        """diag(w) J on J's pattern (the row index of each entry cached per pattern)."""
        er = self._entry_rows
        if er[0] is not J.indptr:
            er[0] = J.indptr
            er[1] = np.repeat(np.arange(J.shape[0]), np.diff(J.indptr))
        return sp.csr_matrix((J.data * w[er[1]], J.indices, J.indptr), shape=J.shape)

    def weights(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shifted residuals r and row weights w so that A = r @ r, Jw = diag(w) J."""
        if not self.has_con:
            return phi, self.ones
        z = phi + self.lam * (0.5 / self.rho)  # lam is 0 on SOS rows
        w = 1.0 + (np.sqrt(self.rho) - 1.0) * self.con
        w[self.is_in & (z <= 0.0)] = 0.0
        return w * z, w

    def fault_result(self, f: _Fault) -> SolveResult:
        phi = f.phi
        if phi is not None and np.all(np.isfinite(phi)):
            s, me, mi = violations(phi, self.types)
        else:
            s, me, mi = float("nan"), float("inf"), float("inf")
        return SolveResult(
            x=self.x, feasible=False, sos=s, max_eq=me, max_ineq=mi, iterations=self.total_inner,
            outer_iterations=self.outer, evaluations=self.evals,
            time_s=time.perf_counter() - self.t0, status=f"numerical-fault: {f.msg}", history=self.history,
        )

    # --- the solve

    def run(self) -> SolveResult:
        self.first_point()
        opt = self.opt
        status = "max-outer-iterations"
        prev_viol = np.inf
        prev_sos = np.inf
        stall = 0
        for outer in range(1, opt.max_outer + 1):
            self.outer = outer
            step_tol = (max(opt.step_tol, opt.step_tol_first * 0.1 ** (outer - 1)) if self.has_con
                        else opt.step_tol)
            inner, inner_status = self.inner_loop(step_tol)
            s, me, mi = violations(self.phi, self.types)
            viol = max(me, mi)
            self.record(outer, inner, s, me, mi, inner_status)
            if not self.has_con:
                status = "converged" if inner_status == "converged" else inner_status
                break
            if viol <= opt.constraint_tol and (
                inner_status == "line-search"
                or (inner_status == "converged" and (step_tol <= opt.step_tol or abs(s - prev_sos) <= opt.sos_rel_tol * max(s, 1e-12)))
            ):  # a failed line search at a feasible point: no further decrease is attainable
                status = "converged"
                break
            if self.total_inner >= opt.max_inner:
                status = "max-iterations"
                break
            if self.update_multipliers(viol, prev_viol):
                stall += 1
                if stall >= 3:
                    status = "stalled (constraints not satisfiable?)"
                    break
            prev_viol = min(prev_viol, viol)
            prev_sos = s
        return self.result(status)

    def first_point(self) -> None:
        """Evaluate x0 (faults end the solve) and scale the damping to the problem."""
        try:
            phi, J = self.evaluate(self.x)
        except FloatingPointError as e:
            raise _Fault(f"evaluation raised {e}") from None
        if not np.all(np.isfinite(phi)):
            raise _Fault("NaN/Inf in phi at the initial point", phi)
        if not _finite_jac(J):
            raise _Fault("NaN/Inf in the Jacobian at the initial point", phi)
        if J.shape != (self.types.size, self.n):
            raise ValueError(f"Jacobian shape {J.shape} does not match ({self.types.size}, {self.n})")
        self.phi, self.J = phi, J
        # Levenberg damping relative to the problem's curvature scale (max column norm^2 of J)
        self.damping = self.opt.damping * max(
            1.0, float(np.bincount(J.indices, J.data**2, minlength=self.n).max()) if J.nnz else 1.0)

    def record(self, outer: int, inner: int, s: float, me: float, mi: float, inner_status: str) -> None:
        entry = {
            "outer": outer, "inner": inner, "sos": s, "max_eq": me, "max_ineq": mi,
            "rho": self.rho, "damping": self.damping, "inner_status": inner_status,
            "time_s": time.perf_counter() - self.t0,
        }
        self.history.append(entry)
        if self.observer is not None:
            self.observer(dict(entry))

    def update_multipliers(self, viol: float, prev_viol: float) -> bool:
        """The multiplier updates (rai / PHR: lam_h += 2 rho h, lam_g = max(0, lam_g + 2 rho g))
        and the penalty's growth when violations stall; True when rho is at its cap and
        the violation did not fall enough (a stalled outer iteration)."""
        opt, phi, lam, rho = self.opt, self.phi, self.lam, self.rho
        lam[self.is_eq] += 2.0 * rho * phi[self.is_eq]
        lam[self.is_in] = np.maximum(0.0, lam[self.is_in] + 2.0 * rho * phi[self.is_in])
        stalled = False
        if viol > 0.25 * prev_viol and viol > opt.constraint_tol:
            if rho >= opt.rho_max:
                stalled = True
            self.rho = min(rho * opt.rho_factor, opt.rho_max)
        return stalled

    def result(self, status: str) -> SolveResult:
        s, me, mi = violations(self.phi, self.types)
        feasible = bool(me <= self.tol.eq and mi <= self.tol.ineq)
        if not feasible and status == "converged":
            status = "infeasible"
        elif not feasible and not status.startswith("numerical"):
            status = f"infeasible ({status})"
        return SolveResult(
            x=self.x, feasible=feasible, sos=s, max_eq=me, max_ineq=mi, iterations=self.total_inner,
            outer_iterations=self.outer, evaluations=self.evals, time_s=time.perf_counter() - self.t0,
            status=status, history=self.history,
        )

    # --- the inner loop

    def inner_loop(self, step_tol: float) -> tuple[int, str]:
        """Gauss-Newton steps on the augmented Lagrangian at fixed multipliers; returns
        (steps taken, why the loop ended)."""
        opt = self.opt
        self.r, self.w = self.weights(self.phi)
        self.A = float(self.r @ self.r)
        inner = 0
        inner_status = "max-inner"
        while inner < opt.max_inner_per_outer and self.total_inner < opt.max_inner:
            inner += 1
            self.total_inner += 1
            stop, why = self.inner_step(step_tol)
            if why is not None:
                inner_status = why
            if stop:
                break
        return inner, inner_status

    def solve_step(self, m: _Model, wv: np.ndarray, g_: np.ndarray) -> np.ndarray | None:
        """The damped normal equations' step; the damping grows x10 while the matrix is
        not positive definite (None once it exceeds its cap)."""
        while True:
            try:
                if m.gram is not None:
                    return solve_banded_normal(m.gram.weighted(m.prods, wv), -g_, self.damping)
                if m.method == "dense":
                    return solve_dense(m.weighted_jac(wv), -g_, self.damping)
                return solve_spd(m.method, m.weighted_jac(wv), -g_, self.damping, self.cache.bandwidth,
                                 limit_threads=False)
            except SolveFailed:
                self.damping *= 10.0
                if self.damping > self.opt.damping_max:
                    return None

    def activate_ineq(self, m: _Model, dx: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Re-solve with the inactive INEQ rows that the linear model says the step
        would violate (z + J dx > 0) counted as active: the plain AL Gauss-Newton
        model ignores them and then overshoots into them. Keeps the new step only
        while it stays a descent direction of the true merit A."""
        z = self.phi + self.lam * (0.5 / self.rho)
        wa = m.w
        sr = np.sqrt(self.rho)
        for _ in range(self.opt.ineq_activation):
            zl = z + m.J_dx(dx)
            new = self.is_in & (wa == 0.0) & (zl > 0.0)
            if not new.any():
                break
            wa = wa.copy()
            wa[new] = sr
            dx2 = self.solve_step(m, wa, m.grad(wa, wa * z))
            if dx2 is None or float(g @ dx2) >= 0.0:
                break
            dx = dx2
        return dx

    def direction(self, m: _Model, g: np.ndarray) -> np.ndarray:
        """The Gauss-Newton step at the current point (with the activated rows, and damped
        until it stays within ``max_step``)."""
        opt = self.opt
        dx = self.solve_step(m, m.w, g)
        if dx is None:
            raise _Fault("normal matrix not positive definite", self.phi)
        if opt.ineq_activation and self.has_con:
            dx = self.activate_ineq(m, dx, g)
        # a Gauss-Newton step far beyond where the linearization holds is rejected anyway:
        # damp and re-solve (a linear solve) rather than spend an evaluation on it
        while opt.max_step is not None and self.n and (big := float(np.max(np.abs(dx)))) > opt.max_step:
            self.damping *= min(max(2.0, 1.5 * big / opt.max_step), 100.0)  # |dx| ~ 1/damping once damped
            if self.damping > opt.damping_max:
                raise _Fault("normal matrix not positive definite", self.phi)
            dx = self.solve_step(m, m.w, g)
            if dx is None:
                raise _Fault("normal matrix not positive definite", self.phi)
            if opt.ineq_activation and self.has_con:
                dx = self.activate_ineq(m, dx, g)
        return dx

    def inner_step(self, step_tol: float) -> tuple[bool, str | None]:
        """One step: (stop the inner loop?, its new status or None)."""
        m = _Model(self, self.J, self.w)
        g = m.grad(self.w, self.r)  # half the gradient of A
        dx = self.direction(m, g)
        slope = 2.0 * float(g @ dx)  # directional derivative of A (< 0)
        if self.opt.step_control == "lm":
            trial = self.lm_trial(m, dx, slope, step_tol)
            alpha = 1.0
        else:
            trial, alpha = self.line_search(dx, slope, step_tol)
        if not isinstance(trial, _Trial):
            return trial
        return self.accept(trial, alpha * dx if self.n else dx, step_tol)

    def lm_trial(self, m: _Model, dx: np.ndarray, slope: float, step_tol: float) -> Any:
        """Levenberg-Marquardt (Nielsen): one evaluation per step, damping from the gain
        ratio of actual to predicted decrease. Measured on the tower: plain, about as
        many evaluations as the line search on keyframes, 1.6x more on full paths;
        with ineq_activation and max_step, 2-3x fewer on keyframes (KEYFRAME_OPTIONS).
        Returns the accepted trial (xn, phin, Jn, rn, wn, An) or the inner loop's verdict."""
        opt, phi, A = self.opt, self.phi, self.A
        if opt.ineq_activation and self.has_con:
            # the decrease the piecewise model predicts: INEQ rows count only where
            # the linearization leaves them violated (the step may have activated some)
            zl = phi + self.lam * (0.5 / self.rho) + m.J_dx(dx)
            zl[self.is_in] = np.maximum(zl[self.is_in], 0.0)
            wl = 1.0 + (np.sqrt(self.rho) - 1.0) * self.con
            ml = wl * zl
            pred = A - float(ml @ ml)
        else:
            Jdx = m.Jw @ dx if m.Jw is not None else self.w * (self.J @ dx)
            pred = -(slope + float(Jdx @ Jdx))
        xn = self.x + dx
        Jn = None
        accepted = False
        if pred <= 0.0 and opt.ineq_activation:  # the model promises nothing: no evaluation
            phin, gain = phi, -1.0
        else:
            phin, Jn = self.evaluate(xn)
        if np.all(np.isfinite(phin)) and phin is not phi:
            rn, wn = self.weights(phin)
            An = float(rn @ rn)
            gain = (A - An) / pred if pred > 0 else -1.0
            accepted = gain > opt.lm_accept
        if accepted:
            self.damping = max(self.damping * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), opt.damping_min)
            self.nu = 2.0
            self.rejects = 0
            return _Trial(xn, phin, Jn, rn, wn, An)
        self.damping = min(self.damping * self.nu, opt.damping_max)
        self.nu *= 2.0
        self.rejects += 1
        if self.damping >= opt.damping_max or np.max(np.abs(dx)) < step_tol or self.rejects > opt.max_rejects:
            if not np.all(np.isfinite(phin)):
                raise _Fault("NaN/Inf in phi along every step", phi)
            return True, "line-search"
        return False, None

    def line_search(self, dx: np.ndarray, slope: float, step_tol: float) -> tuple[Any, float]:
        """Backtracking (Armijo) along dx; the damping follows how far it had to cut.
        Returns (the accepted trial or the inner loop's verdict, the step fraction)."""
        opt, A = self.opt, self.A
        alpha = 1.0
        accepted = False
        for _ in range(opt.max_backtracks):
            xn = self.x + alpha * dx
            phin, Jn = self.evaluate(xn)
            if np.all(np.isfinite(phin)):
                rn, wn = self.weights(phin)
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
            if not np.all(np.isfinite(phin)) and self.damping >= opt.damping_max:
                raise _Fault("NaN/Inf in phi along every step", self.phi)
            self.damping = min(self.damping * 10.0, opt.damping_max)
            stop = bool(np.max(np.abs(dx)) * alpha < step_tol or self.damping >= opt.damping_max)
            return (stop, "line-search"), alpha
        if alpha == 1.0:
            # with hysteresis: not straight back to a damping whose step just failed
            if not (opt.damping_hysteresis and self.short_before):
                self.damping = max(self.damping / 3.0, opt.damping_min)
        elif alpha < 0.25:
            self.damping = min(self.damping * 3.0, opt.damping_max)
        self.short_before = alpha < 0.25
        return _Trial(xn, phin, Jn, rn, wn, An), alpha

    def accept(self, trial: _Trial, step_vec: np.ndarray, step_tol: float) -> tuple[bool, str | None]:
        """Move to the accepted trial point; converged when the step or the decrease is tiny."""
        xn, phin, Jn, rn, wn, An = trial
        if not _finite_jac(Jn):
            self.x = xn
            raise _Fault("NaN/Inf in the Jacobian", phin)
        step = float(np.max(np.abs(step_vec))) if self.n else 0.0
        dec = self.A - An
        self.x, self.phi, self.J, self.r, self.w, self.A = xn, phin, Jn, rn, wn, An
        opt = self.opt
        if step < step_tol or dec <= max(opt.rel_decrease_tol, opt.rel_decrease_factor * step_tol) * max(An, 1e-300):
            return True, "converged"
        return False, None
