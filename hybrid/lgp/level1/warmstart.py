"""A convex warm start for level 1: one QP with the orientations held fixed.

Why it is convex: with every yaw fixed, an object's position relative to its
supporter's frame is linear in the planar positions, so the support-area
inequalities are exactly linear; the separation of two objects on a common
supporter is linearized along their current centre line (for discs
``r_a + r_b - |d|`` is concave, so its tangent is an upper bound: the linear
constraint is conservative); the spread term ``w (1 - d)`` wants the concave
``-d``, so d is replaced by its tangent, a lower bound of the convex d: the
QP's spread cost majorizes the true one (majorize-minimize) and pushes every
supporter outward along its current direction until a support inequality
stops it, i.e. toward the extreme points of its allowed region. The centring
terms are affine already. The QP is the Gauss-Newton model of psi at the start
point in the xy columns, solved globally with its constraints, plus a trust box.

The QP is solved by clarabel directly (its data changes with every structure,
so cvxpy's ~7 ms compile would cost more than the whole level-1 solve);
:func:`warm_start_qp_cvxpy` states the same QP in cvxpy for cross-checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from hybrid.komo.nlp import EQ, INEQ, SOS

DENSE_MAX_DIM = 100  # above this the dense normal matrix makes clarabel slower (measured)


@dataclass
class WarmStartResult:
    x: np.ndarray
    status: str
    iterations: int  # clarabel interior-point iterations (summed)
    time_s: float
    qp_cost: float  # the model's sos cost at the QP solution


@dataclass
class QPData:
    """min 0.5 z'Pz + q'z  s.t.  A_eq z = b_eq, A_in z <= b_in over the free columns."""

    free: np.ndarray
    P: sp.csc_matrix
    q: np.ndarray
    A_eq: sp.csr_matrix
    b_eq: np.ndarray
    A_in: sp.csr_matrix
    b_in: np.ndarray
    const: float


def linearized_qp(nlp, x0: np.ndarray, trust: float = 1.0, reg: float = 1e-6,
                  relax: float = 0.0, drop: tuple[str, ...] = ()) -> QPData:
    """The QP model of ``nlp`` at ``x0`` over the non-yaw columns (z = x - x0);
    ``relax`` loosens every linearized inequality (see :func:`warm_start`)."""
    phi, J = nlp.evaluate(x0)
    types = np.asarray(nlp.types)
    col = nlp.space.col
    yaw_cols = col[:, 2][col[:, 2] >= 0]
    free = np.setdiff1d(np.arange(nlp.dim), yaw_cols)
    s, e, g = types == SOS, types == EQ, types == INEQ
    for name in drop:  # rows left to the nonlinear solve
        for lo, hi in getattr(nlp, "row_slices", {}).get(name, []):
            g[lo:hi] = False
    n = free.size
    rs = phi[s]
    if nlp.dim <= DENSE_MAX_DIM:  # small: dense BLAS beats scipy.sparse's per-call overhead
        Jd = J.toarray()[:, free]
        Js = Jd[s]
        Pd = 2.0 * (Js.T @ Js)
        Pd[np.diag_indices(n)] += 2.0 * reg
        P = sp.csc_matrix(Pd)
        q = 2.0 * (Js.T @ rs)
        A_in = sp.csr_matrix(np.vstack([Jd[g], np.eye(n), -np.eye(n)]))
        A_eq = sp.csr_matrix(Jd[e])
    else:
        Jf = J[:, free].tocsr()
        Js = Jf[s]
        P = (2.0 * (Js.T @ Js) + 2.0 * reg * sp.eye(n)).tocsc()
        q = 2.0 * (Js.T @ rs)
        eye = sp.eye(n, format="csr")
        A_in = sp.vstack([Jf[g], eye, -eye], format="csr")
        A_eq = Jf[e]
    b_in = np.concatenate([relax - phi[g], np.full(2 * n, trust)])
    return QPData(free, P, np.asarray(q).ravel(), A_eq, -phi[e], A_in, b_in, float(rs @ rs))


def solve_qp_clarabel(qp: QPData) -> tuple[np.ndarray, str, int]:
    import clarabel

    n = qp.free.size
    A = sp.vstack([qp.A_eq, qp.A_in], format="csc")
    b = np.concatenate([qp.b_eq, qp.b_in])
    cones = []
    if qp.A_eq.shape[0]:
        cones.append(clarabel.ZeroConeT(qp.A_eq.shape[0]))
    cones.append(clarabel.NonnegativeConeT(qp.A_in.shape[0]))
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.presolve_enable = True
    solver = clarabel.DefaultSolver(sp.triu(qp.P, format="csc"), qp.q, A, b, cones, st)
    sol = solver.solve()
    z = np.asarray(sol.x, float) if len(sol.x) == n else np.zeros(n)
    return z, str(sol.status), int(sol.iterations)


def warm_start(nlp, x0: np.ndarray, iterations: int = 1, trust: float = 1.0,
               relax: float = 0.0) -> WarmStartResult:
    """``iterations`` rounds of (linearize at x, solve the QP, x += z): a
    sequential convex start for the nonlinear solve. A QP that fails leaves x.

    ``relax`` > 0 lets the final QP overshoot its active inequalities by that
    much (in the NLP's scaled units): an augmented-Lagrangian Gauss-Newton
    solver only sees constraint rows that are violated, so a start exactly on
    the boundary makes its first steps blind to the active set (huge steps,
    failed line searches); a start just outside keeps them in its model."""
    import time

    t0 = time.perf_counter()
    x = np.asarray(x0, float).copy()
    its, status, cost = 0, "skipped", float("nan")
    for it in range(max(0, iterations)):
        if x.size == 0:
            break
        rel = relax if it == iterations - 1 else 0.0
        qp = linearized_qp(nlp, x, trust, relax=rel)
        if qp.free.size == 0:
            break
        z, status, k = solve_qp_clarabel(qp)
        its += k
        if "Infeasible" in status:
            # separations linearized along the current centre lines can conflict
            # with the support areas (room lies sideways); leave them to the NLP
            qp = linearized_qp(nlp, x, trust, relax=rel, drop=("separation",))
            z, status, k = solve_qp_clarabel(qp)
            its += k
            status = status + " (without separation)"
        if not status.startswith("Solved") and not status.startswith("AlmostSolved"):
            break
        x[qp.free] += z
        cost = float(0.5 * z @ (qp.P @ z) + qp.q @ z + qp.const)
    return WarmStartResult(x, status, its, time.perf_counter() - t0, cost)


def warm_start_qp_cvxpy(qp: QPData) -> np.ndarray:
    """The same QP through cvxpy (for tests and comparison; slow to compile)."""
    import cvxpy as cp

    z = cp.Variable(qp.free.size)
    P = 0.5 * (qp.P + qp.P.T)
    cons = [qp.A_in @ z <= qp.b_in]
    if qp.A_eq.shape[0]:
        cons.append(qp.A_eq @ z == qp.b_eq)
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(P)) + qp.q @ z), cons)
    prob.solve(solver=cp.CLARABEL)
    return np.asarray(z.value, float)
