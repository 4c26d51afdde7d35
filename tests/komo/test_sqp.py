"""The trust-region SQP (level 1's default solver): known optima, SLSQP cross-checks,
infeasibility, bounds, equalities and numerical faults."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from hybrid.komo.nlp import EQ, INEQ, SOS, NLPBase
from hybrid.komo.sqp import SQPOptions, solve_sqp

# every test runs on both QP paths: DAQP on dense matrices (small NLPs) and clarabel
# on sparse ones (what NLPs above SQPOptions.dense_max_dim variables get)
PATHS = pytest.mark.parametrize("dense_max", [200, 0], ids=["daqp", "clarabel"])


class FnNLP(NLPBase):
    """An NLP from plain callables (phi(x), J(x)) and row types (with the optional
    abilities its subclasses declare: bounds, curvature)."""

    def __init__(self, phi, jac, types, x0, bounds=None):
        self._phi, self._jac = phi, jac
        self._types = np.asarray(types, np.int8)
        self._x0 = np.asarray(x0, float)
        if bounds is not None:
            self.bounds = bounds

    @property
    def dim(self):
        return self._x0.size

    @property
    def types(self):
        return self._types

    def initial(self):
        return self._x0.copy()

    def evaluate(self, x):
        return np.asarray(self._phi(x), float), sp.csr_matrix(np.atleast_2d(self._jac(x)))


@PATHS
def test_unconstrained_least_squares_reaches_the_known_minimizer(dense_max):
    A = np.array([[2.0, 0.5], [0.0, 1.0], [1.0, -1.0]])
    b = np.array([1.0, 2.0, -0.5])
    nlp = FnNLP(lambda x: A @ x - b, lambda x: A, [SOS] * 3, [5.0, -5.0])
    res = solve_sqp(nlp, options=SQPOptions(dense_max_dim=dense_max))
    x_star = np.linalg.lstsq(A, b, rcond=None)[0]
    assert res.feasible and res.status == "converged"
    np.testing.assert_allclose(res.x, x_star, atol=1e-6)


@PATHS
def test_active_inequality_gives_the_projected_optimum(dense_max):
    # min |x - (2, 2)|^2  s.t.  x0 + x1 <= 1: optimum (0.5, 0.5), the constraint active
    nlp = FnNLP(lambda x: x - 2.0, lambda x: np.eye(2), [SOS, SOS], [0.0, 0.0])
    nlp2 = FnNLP(lambda x: np.concatenate([x - 2.0, [x[0] + x[1] - 1.0]]),
                 lambda x: np.vstack([np.eye(2), [[1.0, 1.0]]]), [SOS, SOS, INEQ], [0.0, 0.0])
    free = solve_sqp(nlp, options=SQPOptions(dense_max_dim=dense_max))
    res = solve_sqp(nlp2, options=SQPOptions(dense_max_dim=dense_max))
    np.testing.assert_allclose(free.x, [2.0, 2.0], atol=1e-6)
    assert res.feasible
    np.testing.assert_allclose(res.x, [0.5, 0.5], atol=1e-5)
    assert res.max_ineq <= 1e-6


def _slsqp(phi, jac, types, x0):
    types = np.asarray(types)
    s, e, g = types == SOS, types == EQ, types == INEQ
    cons = []
    if e.any():
        cons.append({"type": "eq", "fun": lambda x: phi(x)[e], "jac": lambda x: jac(x)[e]})
    if g.any():
        cons.append({"type": "ineq", "fun": lambda x: -phi(x)[g], "jac": lambda x: -jac(x)[g]})

    def f(x):
        r = phi(x)[s]
        return float(r @ r), 2.0 * jac(x)[s].T @ r

    return minimize(f, x0, jac=True, constraints=cons, method="SLSQP",
                    options={"maxiter": 500, "ftol": 1e-12})


def _assert_matches_slsqp(phi, jac, types, x0, dense_max):
    """Our SQP, polished to tight tolerances, against SLSQP from the same start."""
    ours = solve_sqp(FnNLP(phi, jac, types, x0), options=SQPOptions(
        step_tol=1e-9, rel_decrease_tol=1e-14, max_iterations=300, good_enough_violation=0.0,
        dense_max_dim=dense_max))
    ref = _slsqp(phi, jac, types, x0)
    assert ref.success and ours.feasible
    assert ours.sos == pytest.approx(ref.fun, abs=1e-6)
    np.testing.assert_allclose(ours.x, ref.x, atol=1e-4)


@PATHS
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nonlinear_constrained_problem_matches_slsqp(seed, dense_max):
    # Rosenbrock-like residuals, a disc constraint and a nonlinear equality
    def phi(x):
        return np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0], 0.5 * (x[2] - 0.3),
                         x[0] ** 2 + x[1] ** 2 - 0.8,  # INEQ: inside a disc
                         x[2] - x[0] * x[1]])  # EQ

    def jac(x):
        return np.array([[-20.0 * x[0], 10.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.5],
                         [2 * x[0], 2 * x[1], 0.0], [-x[1], -x[0], 1.0]])

    types = [SOS, SOS, SOS, INEQ, EQ]
    _assert_matches_slsqp(phi, jac, types, np.random.default_rng(seed).uniform(-0.5, 0.5, 3), dense_max)


@PATHS
def test_contradictory_constraints_are_reported_infeasible(dense_max):
    # x <= -1 and x >= 1
    nlp = FnNLP(lambda x: np.array([x[0], x[0] + 1.0, 1.0 - x[0]]),
                lambda x: np.array([[1.0], [1.0], [-1.0]]), [SOS, INEQ, INEQ], [0.3])
    res = solve_sqp(nlp, options=SQPOptions(dense_max_dim=dense_max))
    assert not res.feasible
    assert res.status.startswith("infeasible")
    assert res.max_ineq >= 0.9  # at best the violation is split: 1 on one side


@PATHS
def test_bounds_hold_at_every_iterate(dense_max):
    seen = []

    def phi(x):
        seen.append(x.copy())
        return x - np.array([3.0, -3.0])

    nlp = FnNLP(phi, lambda x: np.eye(2), [SOS, SOS], [0.0, 0.0], bounds=(np.array([-1.0, -1.0]), np.array([1.0, 1.0])))
    res = solve_sqp(nlp, options=SQPOptions(dense_max_dim=dense_max))
    np.testing.assert_allclose(res.x, [1.0, -1.0], atol=1e-7)
    assert all((np.abs(z) <= 1.0 + 1e-12).all() for z in seen)


def test_nan_is_a_numerical_fault_not_an_exception():
    nlp = FnNLP(lambda x: np.array([np.nan]), lambda x: np.array([[1.0]]), [SOS], [0.0])
    res = solve_sqp(nlp)
    assert not res.feasible and res.status.startswith("numerical-fault")


@PATHS
def test_tower_end_state_matches_on_both_qp_paths(dense_max):
    """A real psi (boards side by side: split separation rows, stability) gives the
    same optimum through DAQP and clarabel, and both match the AL's within its precision."""
    from hybrid.komo.front import Algorithm, SolveOptions
    from hybrid.lgp.level1.solve import Level1Options, solve_end_state
    from hybrid.objectives.tower import TowerObjective
    from tests.objectives.helpers import structure
    from tests.objectives.test_tower import STRUCTS

    sup, geo = STRUCTS["boards-side-by-side"]
    ks = structure(sup)
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options(solver_options=SolveOptions(
        sqp=SQPOptions(dense_max_dim=dense_max, good_enough_violation=0.0,
                       step_tol=1e-8, rel_decrease_tol=1e-12, max_iterations=300))))
    al = solve_end_state(ks, geo, TowerObjective(), Level1Options(algorithm=Algorithm.AL, precision="precise"))
    assert res.feasible and al.feasible
    assert res.cost <= al.cost + 1e-4


class CurvedNLP(FnNLP):
    """min |x - c|^2 over the unit disc, tangentially: the start lies on the rim and the
    optimum further along it, so every step slides along an active curved constraint.
    ``curvature`` is the disc row's exact Hessian times its multiplier (2 I per unit)."""

    def __init__(self):
        c = np.array([-0.2, 3.0])
        super().__init__(lambda x: np.concatenate([x - c, [x @ x - 1.0]]),
                         lambda x: np.vstack([np.eye(2), 2.0 * x[None, :]]), [SOS, SOS, INEQ],
                         [1.0, 0.0])
        self.target = c / np.linalg.norm(c)
        self.calls = 0

    def curvature(self, x, w):
        self.calls += 1
        assert w.shape == (3,) and w[2] >= 0.0 and not w[:2].any()
        return 2.0 * w[2] * np.eye(2)


def test_constraint_curvature_is_used_and_reaches_the_optimum_sooner():
    opts = {"step_tol": 1e-9, "rel_decrease_tol": 1e-14, "good_enough_violation": 0.0, "max_iterations": 200}
    plain_nlp, curved_nlp = CurvedNLP(), CurvedNLP()
    plain = solve_sqp(plain_nlp, options=SQPOptions(curvature=False, **opts))
    curved = solve_sqp(curved_nlp, options=SQPOptions(**opts))
    assert plain_nlp.calls == 0 and curved_nlp.calls > 0
    for res in (plain, curved):
        assert res.feasible
        np.testing.assert_allclose(res.x, curved_nlp.target, atol=1e-5)
    # the Lagrangian's Hessian makes the steps along the rim Newton steps
    assert curved.iterations < plain.iterations


def test_a_rejected_step_reuses_the_qp_workspace_and_changes_nothing(monkeypatch):
    """After a rejected step the QP at the same point in the smaller box keeps the last
    QP's rows (a superset of the near rows there), so DAQP's workspace is reused with
    new bounds: at one point and Hessian a new setup only ever adds rows (screening),
    never drops them. The iterates are those of a fresh setup for every QP."""
    import hybrid.komo.sqp as sqp_mod
    from hybrid.lgp.level1.solve import Level1Options, solve_end_state
    from hybrid.objectives.tower import TowerObjective
    from tests.objectives.helpers import structure
    from tests.objectives.test_tower import STRUCTS

    sup, geo = STRUCTS["boards-on-table-and-board"]  # rejected steps with rows leaving the near set
    real = sqp_mod._QPCache.solve
    setups: dict[tuple[int, int], list[set[int]]] = {}
    hits = []

    def counting(self, H, f, point, idx, *rest):
        hit = (self.model is not None and self.H is H and self.f is f and self.point == point
               and self.rows == idx.tobytes())
        hits.append(hit)
        if not hit:
            setups.setdefault((point, id(H)), []).append(set(idx.tolist()))
        return real(self, H, f, point, idx, *rest)

    def solve(qp_solve):
        monkeypatch.setattr(sqp_mod._QPCache, "solve", qp_solve)
        return solve_end_state(structure(sup), geo, TowerObjective(), Level1Options())

    reused = solve(counting)
    assert any(hits)
    for rows in setups.values():
        assert all(a < b for a, b in itertools.pairwise(rows))

    def fresh(self, *args):
        self.model = None  # a new setup for every QP
        return real(self, *args)

    cold = solve(fresh)
    assert reused.iterations == cold.iterations
    assert reused.poses.keys() == cold.poses.keys()
    for name, pose in reused.poses.items():
        np.testing.assert_allclose(pose, cold.poses[name], atol=1e-9)


@pytest.mark.parametrize("first", [True, False])
def test_a_clearly_infeasible_start_takes_a_restoration_step_first(first):
    # min |x - (2, 2)|^2  s.t.  x0 + x1 <= 1 from (3, 3), violated by 5: the optimum is
    # (0.5, 0.5) either way; restore_first only changes how the first step is found
    nlp = FnNLP(lambda x: np.concatenate([x - 2.0, [x[0] + x[1] - 1.0]]),
                lambda x: np.vstack([np.eye(2), [[1.0, 1.0]]]), [SOS, SOS, INEQ], [3.0, 3.0])
    res = solve_sqp(nlp, options=SQPOptions(restore_first=first, trust=4.0))  # box holds a feasible step
    assert res.feasible
    np.testing.assert_allclose(res.x, [0.5, 0.5], atol=1e-5)
    assert res.history[0]["mode"] == ("restore" if first else "opt")


@PATHS
@pytest.mark.parametrize("seed", [0, 1])
def test_interleaved_row_types_match_slsqp(seed, dense_max):
    # the problem of test_nonlinear_constrained_problem_matches_slsqp with its rows
    # interleaved (SOS, INEQ, SOS, EQ, SOS, INEQ): no type is one contiguous run, so the
    # solver gathers every type's rows by index instead of slicing them
    def phi(x):
        return np.array([10.0 * (x[1] - x[0] ** 2), x[0] ** 2 + x[1] ** 2 - 0.8, 1.0 - x[0],
                         x[2] - x[0] * x[1], 0.5 * (x[2] - 0.3), x[0] - 0.9])

    def jac(x):
        return np.array([[-20.0 * x[0], 10.0, 0.0], [2 * x[0], 2 * x[1], 0.0], [-1.0, 0.0, 0.0],
                         [-x[1], -x[0], 1.0], [0.0, 0.0, 0.5], [1.0, 0.0, 0.0]])

    types = [SOS, INEQ, SOS, EQ, SOS, INEQ]
    _assert_matches_slsqp(phi, jac, types, np.random.default_rng(seed).uniform(-0.5, 0.5, 3), dense_max)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_jacobian_entry_is_a_numerical_fault(bad):
    # phi is finite: only the Jacobian's check can catch it
    J = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    J[2, 1] = bad
    nlp = FnNLP(lambda x: np.array([x[0], x[1], x[0] + x[1] - 1.0]), lambda x: J, [SOS, SOS, INEQ], [0.0, 0.0])
    res = solve_sqp(nlp)
    assert not res.feasible and res.status == "numerical-fault: NaN/Inf at the initial point"


def test_row_selectors_slice_contiguous_rows_and_index_the_others():
    from hybrid.komo.sqp import _selector, _take_rows

    J = np.arange(24.0).reshape(6, 4)
    for mask in ([0, 1, 1, 1, 0, 0], [1, 0, 1, 0, 0, 1], [0] * 6, [1] * 6):
        mask = np.array(mask, bool)
        sel = _selector(mask)
        assert isinstance(sel, slice) == (mask.sum() == 0 or np.ptp(np.flatnonzero(mask)) + 1 == mask.sum())
        np.testing.assert_array_equal(_take_rows(J, sel), J[mask])
        np.testing.assert_array_equal(_take_rows(sp.csr_matrix(J), sel).toarray(), J[mask])
        out = np.empty((int(mask.sum()), 4))
        np.testing.assert_array_equal(_take_rows(J, sel, out), J[mask])


def test_active_flags_mark_the_bound_each_multiplier_is_active_at():
    from hybrid.komo.sqp import _SENSE_ACTIVE, _SENSE_LOWER, _active_flags

    lam = np.array([0.5, -0.25, 0.0, -0.0, 1e-300, -1e-300, np.nan])
    expected = [_SENSE_ACTIVE, _SENSE_ACTIVE | _SENSE_LOWER, 0, 0, _SENSE_ACTIVE, _SENSE_ACTIVE | _SENSE_LOWER, 0]
    flags = _active_flags(lam)
    assert flags.dtype == np.int32
    np.testing.assert_array_equal(flags, expected)


@pytest.mark.parametrize("ne", [0, 2])
def test_qp_rows_in_buffers_equal_the_stacked_arrays(ne):
    from hybrid.komo.sqp import _Linearization, _QPBuffers

    rng = np.random.default_rng(ne)
    n, ng = 3, 6
    lin = _Linearization(rng.normal(size=2), rng.normal(size=(2, n)), rng.normal(size=ne), rng.normal(size=(ne, n)),
                         rng.normal(size=ng), rng.normal(size=(ng, n)), -rng.uniform(size=n), rng.uniform(size=n), 1)
    buf = _QPBuffers(n, ne, ng)
    for idx in (np.array([0, 2, 5]), np.arange(ng), np.zeros(0, np.int64), np.array([4])):
        ref = lin.qp_rows(idx)
        got = lin.qp_rows(idx, buf)
        for a, b in zip(ref, got):
            assert a.shape == b.shape and a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
        assert got[0].flags.c_contiguous and all(v.flags.c_contiguous for v in got[1:])


def test_clarabel_triangles_are_kept_for_the_last_two_hessians():
    from hybrid.komo.sqp import _QPCache

    cache = _QPCache(3, 0, 2, dense=False)
    assert cache.buf is None
    H1, H2, H3 = np.eye(3) * 1e-4, sp.csr_matrix(np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 1.0]])), np.eye(3)
    P1 = cache.triu(H1)
    np.testing.assert_array_equal(P1.toarray(), np.triu(H1))
    assert P1.format == "csc"
    P2 = cache.triu(H2)
    np.testing.assert_array_equal(P2.toarray(), np.triu(H2.toarray()))
    assert cache.triu(H1) is P1 and cache.triu(H2) is P2  # the same Hessian objects: kept
    cache.triu(H3)
    assert cache.triu(H2) is P2 and cache.triu(H1) is not P1  # only the last two
    assert cache.triu(np.eye(3) * 1e-4) is not cache.triu(H1)  # equal values, another object: rebuilt


def test_clarabel_objective_matrix_equals_the_stacked_coo_conversion():
    # P = [triu(H) 0; 0 I_k] from triu(H)'s CSC arrays with the slack columns appended: the
    # arrays scipy's COO -> CSC conversion of the stacked entries gives (clarabel sees the same)
    from hybrid.komo.sqp import _triu_csc

    rng = np.random.default_rng(0)
    for t in range(20):
        n, k = int(rng.integers(1, 20)), int(rng.integers(0, 25))
        A = sp.random(n + 5, n, density=0.3, random_state=t, format="csr")
        H = (A.T @ A).tocsr() if t % 2 else (A.T @ A).toarray()
        Pu = sp.triu(H if sp.issparse(H) else sp.csr_matrix(H), format="coo")
        ar = n + np.arange(k)
        ref = sp.csc_matrix((np.concatenate([Pu.data, np.ones(k)]), (np.concatenate([Pu.row, ar]),
                             np.concatenate([Pu.col, ar]))), shape=(n + k, n + k))
        Pc = _triu_csc(H)
        got = sp.csc_matrix((np.concatenate([Pc.data, np.ones(k)]), np.concatenate([Pc.indices, ar]),
                             np.concatenate([Pc.indptr, Pc.indptr[-1] + np.arange(1, k + 1)])), shape=(n + k, n + k))
        assert got.data.tobytes() == ref.data.tobytes()
        np.testing.assert_array_equal(got.indices, ref.indices)
        np.testing.assert_array_equal(got.indptr, ref.indptr)


# --- restoration by semismooth Newton (SQPOptions.newton_restoration_dim) -----------------

def _exact_restoration(H, A, b, lo, hi):
    """min 1/2 d'Hd + 1/2 |t|^2 s.t. A d - t <= b, lo <= d <= hi, by clarabel (the
    slack form of the same problem)."""
    import clarabel

    n, m = H.shape[0], A.shape[0]
    P = sp.block_diag([sp.csc_matrix(np.triu(H)), sp.eye(m)], format="csc")
    G = sp.vstack([sp.hstack([sp.csr_matrix(A), -sp.eye(m)]), sp.hstack([sp.eye(n), sp.csr_matrix((n, m))]),
                   sp.hstack([-sp.eye(n), sp.csr_matrix((n, m))])], format="csc")
    st = clarabel.DefaultSettings()
    st.verbose = False
    sol = clarabel.DefaultSolver(P, np.zeros(n + m), G, np.concatenate([b, hi, -lo]),
                                 [clarabel.NonnegativeConeT(m + 2 * n)], st).solve()
    return np.asarray(sol.x)[:n]


@pytest.mark.parametrize("seed", range(6))
def test_newton_restoration_reaches_the_minimizer_of_its_model(seed):
    from hybrid.komo.sqp import _newton_restoration

    rng = np.random.default_rng(seed)
    n, m = 8, 20
    B = rng.normal(size=(n, n))
    H = 0.1 * B @ B.T + 1e-3 * np.eye(n)
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m) - 1.0  # many rows violated at d = 0
    lo, hi = -np.full(n, 0.3), np.full(n, 0.3)

    def model(d):
        v = np.maximum(A @ d - b, 0.0)
        return 0.5 * d @ H @ d + 0.5 * v @ v

    ref = _exact_restoration(H, A, b, lo, hi)
    d = _newton_restoration(H, A, b, lo, hi, steps=50)
    assert np.all(d >= lo - 1e-9) and np.all(d <= hi + 1e-9)
    assert model(d) == pytest.approx(model(ref), rel=1e-6, abs=1e-9)
    # a few steps already descend (what restoration needs)
    d3 = _newton_restoration(H, A, b, lo, hi, steps=3)
    assert model(d3) < model(np.zeros(n))


@PATHS
def test_newton_restoration_gives_the_same_verdicts_on_small_problems(dense_max):
    # x <= -1 and x >= 1: infeasible; and a disc problem from outside the disc: feasible
    bad = FnNLP(lambda x: np.array([x[0], x[0] + 1.0, 1.0 - x[0]]),
                lambda x: np.array([[1.0], [1.0], [-1.0]]), [SOS, INEQ, INEQ], [0.3])
    res = solve_sqp(bad, options=SQPOptions(newton_restoration_dim=0, dense_max_dim=dense_max))
    assert not res.feasible and res.status.startswith("infeasible") and res.max_ineq >= 0.9
    disc = CurvedNLP()
    disc._x0 = np.array([2.0, 2.0])  # far outside the unit disc: restoration first
    opts = SQPOptions(newton_restoration_dim=0, step_tol=1e-9, rel_decrease_tol=1e-14,
                      good_enough_violation=0.0, max_iterations=200, dense_max_dim=dense_max)
    res = solve_sqp(disc, options=opts)
    assert res.history[0]["mode"] == "restore"
    assert res.feasible
    np.testing.assert_allclose(res.x, disc.target, atol=1e-5)


class TwoDiscs(FnNLP):
    """min |x - (3, 0.5)|^2 within two overlapping unit discs (centres 0 and (0.5, 0)),
    with the discs' exact curvature: from outside both, restoration comes first."""

    def __init__(self, x0):
        c, o = np.array([3.0, 0.5]), np.array([0.5, 0.0])
        super().__init__(lambda x: np.concatenate([x - c, [x @ x - 1.0, (x - o) @ (x - o) - 1.0]]),
                         lambda x: np.vstack([np.eye(2), 2.0 * x[None, :], 2.0 * (x - o)[None, :]]),
                         [SOS, SOS, INEQ, INEQ], x0)

    def curvature(self, x, w):
        return 2.0 * (w[2] + w[3]) * np.eye(2)


@pytest.mark.parametrize("x0", [[0.0, 3.0], [-2.0, 2.5], [1.0, -3.0]])
def test_newton_restoration_hands_over_to_the_step_qp_before_it_is_feasible(x0):
    # the Newton steps' curvature term keeps a linear residual, so the soft QP's test
    # (1e-3 of the violation left) would restore all the way; newton_switch hands over
    # sooner, and the optimum is the same
    opts = {"newton_restoration_dim": 0, "good_enough_violation": 0.0, "step_tol": 1e-9,
            "rel_decrease_tol": 1e-14}
    runs = {sw: solve_sqp(TwoDiscs(x0), options=SQPOptions(newton_switch=sw, **opts)) for sw in (0.05, 1e-3)}
    restorations = {sw: sum(h["mode"] == "restore" for h in r.history) for sw, r in runs.items()}
    assert restorations[0.05] < restorations[1e-3]
    assert runs[0.05].feasible and runs[1e-3].feasible
    np.testing.assert_allclose(runs[0.05].x, runs[1e-3].x, atol=1e-6)
