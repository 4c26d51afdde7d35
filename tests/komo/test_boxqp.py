"""The bound-constrained QP solver against DAQP's solution and the KKT conditions,
on each of its paths: the primal active set, the least-distance DAQP fallback
after too many active-set changes, and the fallback for a matrix LAPACK cannot
factor."""

import daqp
import numpy as np
import pytest

from hybrid.komo.boxqp import box_qp


def _problem(seed: int, n: int, width: float, cond: float = 1.0):
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(n, n))
    Q = B @ B.T / n + cond * np.eye(n)
    c = rng.normal(size=n)
    lo = -width * rng.uniform(0.0, 1.0, n)
    hi = width * rng.uniform(0.0, 1.0, n)
    lo[: n // 10] = 0.0  # some bounds through the start x = 0 (a degenerate first step)
    return Q, c, lo, hi


def _daqp(Q, c, lo, hi):
    x, _, flag, info = daqp.solve(Q, c, np.zeros((0, c.size)), hi.copy(), lo.copy(), np.zeros(c.size, np.int32))
    assert flag == 1
    return np.asarray(x), np.asarray(info["lam"])


def _assert_kkt(Q, c, lo, hi, x, lam, tol=1e-8):
    """Feasible, stationary (Q x + c + lam = 0), lam > 0 only at an upper bound and
    < 0 only at a lower one."""
    assert np.all(x >= lo - tol) and np.all(x <= hi + tol)
    np.testing.assert_allclose(Q @ x + c + lam, 0.0, atol=1e-7)
    assert np.all(np.abs(x[lam > tol] - hi[lam > tol]) < tol)
    assert np.all(np.abs(x[lam < -tol] - lo[lam < -tol]) < tol)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("width, changes", [(10.0, 3), (0.3, 3), (0.05, 3), (0.05, 200)])
def test_box_qp_matches_daqp_and_satisfies_kkt(seed, width, changes):
    # wide boxes: few bounds active (the active-set path); narrow ones: many (with 3
    # changes allowed, the least-distance fallback; with 200, the active set alone)
    Q, c, lo, hi = _problem(seed, 40, width)
    x, flag, lam = box_qp(Q, c, lo, hi, np.zeros(40, np.int32), changes=changes)
    assert flag == 1
    _assert_kkt(Q, c, lo, hi, x, lam)
    xd, _ = _daqp(Q, c, lo, hi)
    np.testing.assert_allclose(x, xd, atol=1e-6)


def test_both_paths_are_exercised_and_agree(monkeypatch):
    # the same QP with many active bounds through the active set (enough changes) and
    # through the least-distance fallback (too few): one solution
    Q, c, lo, hi = _problem(3, 30, 0.05)
    x_ref, _ = _daqp(Q, c, lo, hi)
    assert np.count_nonzero((np.abs(x_ref - lo) < 1e-9) | (np.abs(x_ref - hi) < 1e-9)) > 3
    calls = []
    real = daqp.solve
    monkeypatch.setattr(daqp, "solve", lambda *a, **k: calls.append(1) or real(*a, **k))
    for changes in (0, 2, 500):
        calls.clear()
        x, flag, lam = box_qp(Q, c, lo, hi, np.zeros(30, np.int32), changes=changes)
        assert flag == 1
        np.testing.assert_allclose(x, x_ref, atol=1e-6)
        _assert_kkt(Q, c, lo, hi, x, lam)
        assert len(calls) == (changes < 500)  # the active set alone solved it, given the changes


def test_only_the_lower_triangle_is_read():
    Q, c, lo, hi = _problem(1, 20, 0.2)
    garbage = np.tril(Q) + np.triu(np.full_like(Q, 7.0), 1)
    x, _, _ = box_qp(garbage, c, lo, hi, np.zeros(20, np.int32))
    np.testing.assert_allclose(x, _daqp(Q, c, lo, hi)[0], atol=1e-6)


def test_an_interior_minimizer_is_returned_with_no_active_bound():
    Q, c, _, _ = _problem(2, 15, 1.0)
    lo, hi = -1e3 * np.ones(15), 1e3 * np.ones(15)
    x, flag, lam = box_qp(Q, c, lo, hi, np.zeros(15, np.int32))
    np.testing.assert_allclose(x, np.linalg.solve(Q, -c), atol=1e-10)
    assert flag == 1 and not lam.any()


def test_a_matrix_lapack_cannot_factor_goes_to_daqp():
    # positive semidefinite with a zero direction: LAPACK's Cholesky stops, DAQP's
    # regularization solves it; the box holds the free direction
    n = 6
    Q = np.diag([1.0, 2.0, 3.0, 1.0, 1.0, 0.0])
    c = np.array([1.0, -1.0, 0.5, 0.0, 2.0, -1.0])
    lo, hi = -0.2 * np.ones(n), 0.3 * np.ones(n)
    x, flag, _ = box_qp(Q, c, lo, hi, np.zeros(n, np.int32))
    assert flag == 1
    np.testing.assert_allclose(x, np.clip(-c / np.maximum(np.diag(Q), 1e-300), lo, hi), atol=1e-5)


def test_a_box_that_excludes_the_origin_is_still_solved():
    Q, c, _, _ = _problem(4, 12, 1.0)
    lo, hi = np.full(12, 0.1), np.full(12, 0.5)  # x = 0 infeasible: no active-set start
    x, flag, lam = box_qp(Q, c, lo, hi, np.zeros(12, np.int32))
    assert flag == 1
    _assert_kkt(Q, c, lo, hi, x, lam)
    np.testing.assert_allclose(x, _daqp(Q, c, lo, hi)[0], atol=1e-6)
