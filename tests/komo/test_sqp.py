"""The trust-region SQP (level 1's default solver): known optima, SLSQP cross-checks,
infeasibility, bounds, equalities and numerical faults."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from hybrid.komo.nlp import EQ, INEQ, SOS
from hybrid.komo.sqp import SQPOptions, solve_sqp


class FnNLP:
    """An NLP from plain callables (phi(x), J(x)) and row types."""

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


def test_unconstrained_least_squares_reaches_the_known_minimizer():
    A = np.array([[2.0, 0.5], [0.0, 1.0], [1.0, -1.0]])
    b = np.array([1.0, 2.0, -0.5])
    nlp = FnNLP(lambda x: A @ x - b, lambda x: A, [SOS] * 3, [5.0, -5.0])
    res = solve_sqp(nlp)
    x_star = np.linalg.lstsq(A, b, rcond=None)[0]
    assert res.feasible and res.status == "converged"
    np.testing.assert_allclose(res.x, x_star, atol=1e-6)


def test_active_inequality_gives_the_projected_optimum():
    # min |x - (2, 2)|^2  s.t.  x0 + x1 <= 1: optimum (0.5, 0.5), the constraint active
    nlp = FnNLP(lambda x: x - 2.0, lambda x: np.eye(2), [SOS, SOS], [0.0, 0.0])
    nlp2 = FnNLP(lambda x: np.concatenate([x - 2.0, [x[0] + x[1] - 1.0]]),
                 lambda x: np.vstack([np.eye(2), [[1.0, 1.0]]]), [SOS, SOS, INEQ], [0.0, 0.0])
    free = solve_sqp(nlp)
    res = solve_sqp(nlp2)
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


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nonlinear_constrained_problem_matches_slsqp(seed):
    # Rosenbrock-like residuals, a disc constraint and a nonlinear equality
    def phi(x):
        return np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0], 0.5 * (x[2] - 0.3),
                         x[0] ** 2 + x[1] ** 2 - 0.8,  # INEQ: inside a disc
                         x[2] - x[0] * x[1]])  # EQ

    def jac(x):
        return np.array([[-20.0 * x[0], 10.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.5],
                         [2 * x[0], 2 * x[1], 0.0], [-x[1], -x[0], 1.0]])

    types = [SOS, SOS, SOS, INEQ, EQ]
    x0 = np.random.default_rng(seed).uniform(-0.5, 0.5, 3)
    ours = solve_sqp(FnNLP(phi, jac, types, x0), options=SQPOptions(step_tol=1e-9, rel_decrease_tol=1e-14,
                                                                    max_iterations=300))
    ref = _slsqp(phi, jac, types, x0)
    assert ref.success and ours.feasible
    assert ours.sos == pytest.approx(ref.fun, abs=1e-6)
    np.testing.assert_allclose(ours.x, ref.x, atol=1e-4)


def test_contradictory_constraints_are_reported_infeasible():
    # x <= -1 and x >= 1
    nlp = FnNLP(lambda x: np.array([x[0], x[0] + 1.0, 1.0 - x[0]]),
                lambda x: np.array([[1.0], [1.0], [-1.0]]), [SOS, INEQ, INEQ], [0.3])
    res = solve_sqp(nlp)
    assert not res.feasible
    assert res.status.startswith("infeasible")
    assert res.max_ineq >= 0.9  # at best the violation is split: 1 on one side


def test_bounds_hold_at_every_iterate():
    seen = []

    def phi(x):
        seen.append(x.copy())
        return x - np.array([3.0, -3.0])

    nlp = FnNLP(phi, lambda x: np.eye(2), [SOS, SOS], [0.0, 0.0], bounds=(np.array([-1.0, -1.0]), np.array([1.0, 1.0])))
    res = solve_sqp(nlp)
    np.testing.assert_allclose(res.x, [1.0, -1.0], atol=1e-9)
    assert all((np.abs(z) <= 1.0 + 1e-12).all() for z in seen)


def test_nan_is_a_numerical_fault_not_an_exception():
    nlp = FnNLP(lambda x: np.array([np.nan]), lambda x: np.array([[1.0]]), [SOS], [0.0])
    res = solve_sqp(nlp)
    assert not res.feasible and res.status.startswith("numerical-fault")
