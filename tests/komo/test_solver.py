"""The AL Gauss-Newton solver against known optima and scipy.optimize."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize as so
import scipy.sparse as sp

from hybrid.komo.linsolve import StructureCache, half_bandwidth, solve_spd
from hybrid.komo.nlp import EQ, INEQ, SOS, Tolerances
from hybrid.komo.simple import FunctionNLP
from hybrid.komo.solver import SolverOptions, solve


def test_unconstrained_quadratic_known_minimizer():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(12, 5))
    b = rng.normal(size=12)
    nlp = FunctionNLP(lambda x: A @ x - b, np.full(12, SOS), np.zeros(5), jac=lambda x: A)
    res = solve(nlp)
    x_star = np.linalg.lstsq(A, b, rcond=None)[0]
    assert res.status == "converged"
    assert res.feasible
    np.testing.assert_allclose(res.x, x_star, atol=1e-8)
    assert res.sos == pytest.approx(float(np.sum((A @ x_star - b) ** 2)), rel=1e-9)
    assert res.evaluations >= 2 and res.iterations >= 1


def test_rosenbrock_least_squares():
    f = lambda x: np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])
    jac = lambda x: np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]])
    res = solve(FunctionNLP(f, [SOS, SOS], np.array([-1.2, 1.0]), jac=jac))
    assert res.status == "converged"
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-6)
    assert res.sos < 1e-12


def _slsqp(fun_sos, cons, x0, bounds=None):
    out = so.minimize(lambda x: float(np.sum(fun_sos(x) ** 2)), x0, method="SLSQP",
                      constraints=cons, bounds=bounds, options={"ftol": 1e-12, "maxiter": 500})
    assert out.success, out.message
    return out.x


@pytest.mark.parametrize("step_control", ["linesearch", "lm"])
def test_equality_constrained_matches_slsqp(step_control):
    # min (x0-1)^2 + (x1-2)^2 + (x2-0.5)^2  s.t. x0^2 + x1^2 + x2^2 = 1, x0 + x1 = 0.3
    c = np.array([1.0, 2.0, 0.5])
    sosf = lambda x: x - c
    fun = lambda x: np.concatenate([x - c, [x @ x - 1.0, x[0] + x[1] - 0.3]])
    jac = lambda x: np.vstack([np.eye(3), 2 * x, [1.0, 1.0, 0.0]])
    nlp = FunctionNLP(fun, [SOS, SOS, SOS, EQ, EQ], np.array([0.5, 0.1, 0.2]), jac=jac)
    res = solve(nlp, options=SolverOptions(step_control=step_control))
    ref = _slsqp(sosf, [{"type": "eq", "fun": lambda x: x @ x - 1.0},
                        {"type": "eq", "fun": lambda x: x[0] + x[1] - 0.3}], nlp.initial())
    assert res.feasible and res.status == "converged"
    assert res.max_eq < 1e-5
    np.testing.assert_allclose(res.x, ref, atol=1e-4)


_KEYFRAME_LIKE = SolverOptions(step_control="lm", ineq_activation=1, max_step=0.5)


@pytest.mark.parametrize("opts", [None, _KEYFRAME_LIKE, SolverOptions(ineq_activation=2, max_step=0.3),
                                  SolverOptions(max_step=0.5, damping_hysteresis=True)],
                         ids=["default", "lm-activation-cap", "ls-activation-cap", "ls-cap-hysteresis"])
def test_inequality_constrained_matches_slsqp(opts):
    # min |x - c|^2 s.t. x0 + 2 x1 <= 1, x0^2 - x1 <= 0 (one active, one not at the optimum)
    c = np.array([2.0, 1.5])
    fun = lambda x: np.concatenate([x - c, [x[0] + 2 * x[1] - 1.0, x[0] ** 2 - x[1]]])
    jac = lambda x: np.vstack([np.eye(2), [1.0, 2.0], [2 * x[0], -1.0]])
    nlp = FunctionNLP(fun, [SOS, SOS, INEQ, INEQ], np.array([0.0, 0.0]), jac=jac)
    res = solve(nlp, options=opts)
    ref = _slsqp(lambda x: x - c, [{"type": "ineq", "fun": lambda x: 1.0 - x[0] - 2 * x[1]},
                                  {"type": "ineq", "fun": lambda x: x[1] - x[0] ** 2}], nlp.initial())
    assert res.feasible and res.status == "converged"
    np.testing.assert_allclose(res.x, ref, atol=1e-4)
    assert res.max_ineq < 1e-5


@pytest.mark.parametrize("step_control", ["linesearch", "lm", "lm-activation-cap"])
def test_mixed_constraints_and_bounds_match_slsqp(step_control):
    rng = np.random.default_rng(3)
    n = 6
    A = rng.normal(size=(9, n))
    b = rng.normal(size=9)
    a_eq = rng.normal(size=n)
    fun = lambda x: np.concatenate([A @ x - b, [a_eq @ x - 0.5, np.sum(x**2) - 2.0, np.sin(x[0]) - x[1]]])
    jac = lambda x: np.vstack([A, a_eq, 2 * x, np.r_[np.cos(x[0]), -1.0, np.zeros(n - 2)]])
    lo, hi = np.full(n, -0.4), np.full(n, 0.8)
    nlp = FunctionNLP(fun, [SOS] * 9 + [EQ, INEQ, INEQ], np.zeros(n), jac=jac, bounds=(lo, hi))
    opts = _KEYFRAME_LIKE if step_control == "lm-activation-cap" else SolverOptions(step_control=step_control)
    res = solve(nlp, options=opts)
    ref = _slsqp(lambda x: A @ x - b,
                 [{"type": "eq", "fun": lambda x: a_eq @ x - 0.5},
                  {"type": "ineq", "fun": lambda x: 2.0 - np.sum(x**2)},
                  {"type": "ineq", "fun": lambda x: x[1] - np.sin(x[0])}],
                 np.zeros(n), bounds=list(zip(lo, hi)))
    assert res.feasible
    np.testing.assert_allclose(res.x, ref, atol=1e-4)
    assert np.all(res.x >= lo - 1e-5) and np.all(res.x <= hi + 1e-5)


def test_infeasible_problem_reported_infeasible():
    # x0 >= 1 and x0 <= -1 at once
    fun = lambda x: np.array([x[0], 1.0 - x[0], x[0] + 1.0])
    jac = lambda x: np.array([[1.0], [-1.0], [1.0]])
    res = solve(FunctionNLP(fun, [SOS, INEQ, INEQ], np.zeros(1), jac=jac))
    assert not res.feasible
    assert res.status.startswith("infeasible")
    assert res.max_ineq > 1e-3


def test_inconsistent_equalities_infeasible():
    fun = lambda x: np.array([x[0] + x[1] - 1.0, x[0] + x[1] + 1.0])
    jac = lambda x: np.array([[1.0, 1.0], [1.0, 1.0]])
    res = solve(FunctionNLP(fun, [EQ, EQ], np.zeros(2), jac=jac))
    assert not res.feasible and res.max_eq > 0.5


def test_nan_gives_numerical_fault_not_exception():
    fun = lambda x: np.array([x[0] - 1.0, np.nan])
    res = solve(FunctionNLP(fun, [SOS, EQ], np.zeros(1), jac=lambda x: np.ones((2, 1))))
    assert res.status.startswith("numerical-fault")
    assert not res.feasible


def test_nan_in_jacobian_gives_numerical_fault():
    res = solve(FunctionNLP(lambda x: x - 1.0, [SOS], np.zeros(1), jac=lambda x: np.array([[np.inf]])))
    assert res.status.startswith("numerical-fault") and not res.feasible


def test_nan_region_is_backtracked_or_faulted():
    # log is NaN for x <= 0: a full GN step from 3 toward the target overshoots into NaN
    fun = lambda x: np.array([np.log(x[0]) - np.log(0.01)])
    jac = lambda x: np.array([[1.0 / x[0]]])
    with np.errstate(all="ignore"):
        res = solve(FunctionNLP(fun, [SOS], np.array([3.0]), jac=jac))
    assert res.status == "converged"
    np.testing.assert_allclose(res.x, [0.01], rtol=1e-6)


def test_tolerances_decide_feasibility():
    fun = lambda x: np.array([x[0] - 1.0, x[0] - 1.0015])  # sos pulls to 1, eq wants 1.0015
    jac = lambda x: np.ones((2, 1))
    res = solve(FunctionNLP(fun, [SOS, EQ], np.zeros(1), jac=jac), tol=Tolerances(eq=1e-9, ineq=1e-9),
                options=SolverOptions(max_outer=1))
    assert not res.feasible  # one outer iteration at rho=10 leaves a violation > 1e-9


def test_observer_and_history_per_outer_iteration():
    events = []
    fun = lambda x: np.concatenate([x, [x[0] + x[1] - 1.0]])
    jac = lambda x: np.vstack([np.eye(2), [1.0, 1.0]])
    res = solve(FunctionNLP(fun, [SOS, SOS, EQ], np.zeros(2), jac=jac), observer=events.append)
    assert len(events) == res.outer_iterations == len(res.history) >= 2
    assert events[-1]["max_eq"] == pytest.approx(res.max_eq)
    np.testing.assert_allclose(res.x, [0.5, 0.5], atol=1e-5)


@pytest.mark.parametrize("method", ["dense", "banded", "sparse"])
def test_linear_solvers_agree(method):
    rng = np.random.default_rng(1)
    n = 400
    rows, cols = [], []
    for i in range(n - 2):
        rows += [i] * 3
        cols += [i, i + 1, i + 2]
    rows += list(range(n - 2, 2 * n - 2))
    cols += list(range(n))
    J = sp.csr_matrix((rng.normal(size=len(rows)), (rows, cols)), shape=(2 * n - 2, n))
    assert half_bandwidth(J) == 2
    g = rng.normal(size=n)
    ref = np.linalg.solve(J.toarray().T @ J.toarray() + 1e-3 * np.eye(n), g)
    x = solve_spd(method, J, g, 1e-3, half_bandwidth(J))
    np.testing.assert_allclose(x, ref, rtol=1e-8, atol=1e-10)


def test_structure_cache_picks_banded_for_long_chains():
    n = 2000
    J = sp.diags([np.ones(n), np.ones(n - 1)], [0, 1], format="csr")
    c = StructureCache(dense_max_dim=300)
    assert c.choose(J) == "banded" and c.bandwidth == 1
    small = sp.csr_matrix(np.ones((4, 10)))
    assert StructureCache().choose(small) == "dense"
    wide = sp.csr_matrix(np.ones((3, 1000)))
    assert StructureCache().choose(wide) == "sparse"


def test_banded_assembly_widens_for_a_changed_pattern():
    # the cache is keyed on (shape, nnz); a pattern with the same nnz but a wider band
    # must not wrap indices silently
    from hybrid.komo.linsolve import normal_matrix_banded

    n = 50
    J = sp.csr_matrix((np.ones(3), ([0, 1, 2], [0, 10, 20])), shape=(3, n))
    J2 = sp.csr_matrix((np.ones(4), ([0, 0, 1, 2], [0, 30, 10, 20])), shape=(3, n))
    ab = normal_matrix_banded(J2, 0)
    assert ab.shape == (31, n)
    g = np.arange(n, dtype=float)
    x = solve_spd("banded", J2, g, 1e-2, 0)
    ref = np.linalg.solve(J2.toarray().T @ J2.toarray() + 1e-2 * np.eye(n), g)
    np.testing.assert_allclose(x, ref, rtol=1e-9)
    assert J.nnz == 3


def test_pattern_cached_gram_equals_the_sparse_product():
    """BandedGram (small banded problems) against normal_matrix_banded, including
    a row with two entries in one column (they meet twice in J^T J)."""
    from hybrid.komo.linsolve import BandedGram, normal_matrix_banded

    rng = np.random.default_rng(2)
    n = 40
    rows, cols = [], []
    for i in range(n - 3):
        rows += [i] * 4
        cols += [i, i + 1, i + 3, i + 2]  # unsorted within the row
    rows += [n, n]
    cols += [5, 5]  # duplicate column: scipy sums them
    data = rng.normal(size=len(rows))
    J = sp.csr_matrix((data, (rows, cols)), shape=(n + 1, n))
    J.sum_duplicates()  # scipy's canonical form; build the duplicate by hand below
    u = half_bandwidth(J)
    ref = normal_matrix_banded(J, u)
    G = BandedGram(J.indptr, J.indices, n, u)
    np.testing.assert_allclose(G(J.data), ref, atol=1e-12)
    # batched diagonal blocks (rows inside one block of 4 or 7 columns, the rest as pairs), weighted rows
    w = rng.uniform(0.5, 2.0, size=J.shape[0])
    refw = normal_matrix_banded(sp.csr_matrix(sp.diags(w) @ J), u)
    for block in (4, 7):
        Gb = BandedGram(J.indptr, J.indices, n, u, block=block)
        assert Gb.bpos is not None and Gb.ia.size < G.ia.size  # some rows were batched
        ab = Gb.weighted(Gb.products(J.data), w)
        np.testing.assert_allclose(ab[-refw.shape[0]:], refw, atol=1e-12)
        assert np.all(ab[:-refw.shape[0]] == 0.0)
    # a non-canonical CSR with the duplicate kept
    ptr = np.r_[J.indptr[:-1], J.indptr[-2] + 2]
    idx = np.r_[J.indices[:-1], 5, 5]
    val = np.r_[J.data[:-1], 0.3, J.data[-1] - 0.3]  # the same matrix, split in two entries
    Jd = sp.csr_matrix((val, idx, ptr), shape=J.shape)
    Gd = BandedGram(Jd.indptr, Jd.indices, n, u)
    np.testing.assert_allclose(Gd(Jd.data), normal_matrix_banded(Jd, u), atol=1e-12)
    assert Gd.matches(Jd) and not Gd.matches(J)
    np.testing.assert_allclose(Gd(Jd.data), ref, atol=1e-12)
    sc = StructureCache(force="banded")
    assert sc.choose(J) == "banded" and sc.banded_gram(J) is sc.banded_gram(J)


@pytest.mark.parametrize("opts", [SolverOptions(), _KEYFRAME_LIKE, SolverOptions(max_step=0.5, damping_hysteresis=True)],
                         ids=["default", "lm-activation-cap", "ls-cap-hysteresis"])
def test_banded_inequality_chain_matches_slsqp(opts):
    """A 120-variable chain (banded normal matrix, the pattern-cached J^T J) with
    nonlinear inequalities, many active at the optimum: same optimum as SLSQP."""
    n = 120
    t = np.linspace(0, 1, n)
    c = 1.5 * np.sin(6 * t)
    D = sp.diags([np.ones(n - 1), -np.ones(n - 1)], [0, 1], shape=(n - 1, n), format="csr")

    def fun(x):  # track c, smooth, and stay inside x_i^2 + 0.3 x_i <= 1
        return np.concatenate([x - c, 3.0 * (D @ x), x**2 + 0.3 * x - 1.0])

    def jac(x):
        return sp.vstack([sp.eye(n), 3.0 * D, sp.diags(2 * x + 0.3)], format="csr")

    types = [SOS] * (2 * n - 1) + [INEQ] * n
    nlp = FunctionNLP(fun, types, np.zeros(n), jac=jac)
    res = solve(nlp, options=opts)
    ref = _slsqp(lambda x: np.concatenate([x - c, 3.0 * (D @ x)]),
                 [{"type": "ineq", "fun": lambda x: 1.0 - x**2 - 0.3 * x,
                   "jac": lambda x: -np.diag(2 * x + 0.3)}], np.zeros(n))
    assert res.feasible and res.max_ineq < 1e-4
    assert int(np.sum(ref**2 + 0.3 * ref - 1.0 > -1e-6)) >= 10  # many rows active at the optimum
    np.testing.assert_allclose(res.x, ref, atol=2e-3)


def test_front_door_picks_the_solver_from_what_the_nlp_declares():
    """komo.solve: time slices -> the AL, curvature -> the SQP, else by size; an explicit
    algorithm overrides; each solver's settings reach it (max_outer=1 / max_iterations=1)."""
    from hybrid.komo import Algorithm, SolveOptions, choose
    from hybrid.komo import solve as front

    fun = lambda x: np.array([x[0] - 1.0, x[0] - 1.5])
    jac = lambda x: np.ones((2, 1))
    small = FunctionNLP(fun, [SOS, EQ], np.zeros(1), jac=jac)
    assert choose(small) is Algorithm.SQP
    sliced = FunctionNLP(fun, [SOS, EQ], np.zeros(1), jac=jac)
    sliced.block_size = 1
    assert choose(sliced) is Algorithm.AL
    big = FunctionNLP(lambda x: x - 1.0, [SOS] * 300, np.zeros(300), jac=lambda x: np.eye(300))
    assert choose(big) is Algorithm.AL

    class Curved(FunctionNLP):
        def curvature(self, x, w):
            return np.zeros((x.size, x.size))

    curved = Curved(lambda x: x - 1.0, [SOS] * 300, np.zeros(300), jac=lambda x: np.eye(300))
    assert choose(curved) is Algorithm.SQP and choose(curved, Algorithm.AL) is Algorithm.AL
    opts = SolveOptions(al=SolverOptions(max_outer=1))
    r_al = front(sliced, options=opts)
    assert r_al.outer_iterations == 1 and "rho" in r_al.history[0]  # the AL, with its settings
    assert solve(sliced).outer_iterations > 1
    r_sqp = front(small, options=SolveOptions(al=SolverOptions(max_outer=1)))
    assert r_sqp.feasible and "trust" in r_sqp.history[0]  # the SQP, its defaults
    forced = front(small, options=SolveOptions(algorithm=Algorithm.AL, al=SolverOptions(max_outer=1)))
    assert forced.outer_iterations == 1 and "rho" in forced.history[0]
