"""KOMO problem adapter: Jacobians vs central differences, known optimal paths, banded path."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid.komo.features import JointLimits, JointState, Sines
from hybrid.komo.linsolve import StructureCache, half_bandwidth
from hybrid.komo.nlp import EQ, INEQ, SOS
from hybrid.komo.problem import KOMOProblem
from hybrid.komo.simple import central_differences
from hybrid.komo.solver import SolverOptions, solve


def check_jacobian(nlp, x, atol=1e-6, rtol=1e-5):
    phi, J = nlp.evaluate(x)
    num = central_differences(lambda z: nlp.evaluate(z)[0], x, 1e-6)
    np.testing.assert_allclose(J.toarray(), num, atol=atol, rtol=rtol)
    return phi, J


FEATURES = {
    "joint_state": lambda n: JointState(np.arange(n)),
    "joint_subset": lambda n: JointState([0, n - 1]),
    "joint_limits": lambda n: JointLimits(np.arange(n), -0.5, 0.7),
    "sines": lambda n: Sines(np.arange(1, n)),
}


@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("name", sorted(FEATURES))
def test_feature_jacobian_vs_central_differences(name, order):
    rng = np.random.default_rng(order)
    T, n = 6, 3
    P = KOMOProblem(T=T, n=n, prefix=rng.normal(size=(2, n)), tau=0.3)
    P.add(FEATURES[name](n), times=slice(None), type=SOS, order=order,
          scale=rng.uniform(0.5, 2.0), target=rng.normal(size=FEATURES[name](n).dim))
    nlp = P.nlp()
    x = rng.normal(size=nlp.dim)
    phi, J = check_jacobian(nlp, x)
    assert phi.size == T * FEATURES[name](n).dim
    assert np.abs(J.toarray()).sum() > 0  # the check is not vacuous


def test_finite_difference_values_use_the_prefix():
    P = KOMOProblem(T=2, n=1, prefix=np.array([[1.0], [2.0]]), tau=0.5)
    P.add(JointState([0]), times=[0, 1], order=2)
    phi, _ = P.nlp().evaluate(np.array([4.0, 7.0]))
    # t=0: (4 - 2*2 + 1)/0.25 = 4; t=1: (7 - 2*4 + 2)/0.25 = 4
    np.testing.assert_allclose(phi, [4.0, 4.0])


def test_pattern_is_cached_and_stable():
    P = KOMOProblem(T=5, n=2, prefix=np.zeros((2, 2)))
    P.add(Sines([0, 1]), slice(None), order=2)
    nlp = P.nlp()
    _, J1 = nlp.evaluate(np.ones(10))
    _, J2 = nlp.evaluate(np.full(10, 2.0))
    assert np.array_equal(J1.indices, J2.indices) and np.array_equal(J1.indptr, J2.indptr)
    np.testing.assert_allclose(J2.toarray(), central_differences(lambda z: nlp.evaluate(z)[0], np.full(10, 2.0)), atol=1e-6)


def _straight_line_problem(T, n, start, goal):
    P = KOMOProblem(T=T, n=n, prefix=np.repeat(start[None], 2, axis=0), tau=0.1)
    P.add(JointState(np.arange(n)), slice(None), SOS, order=2, name="acc")
    P.add(JointState(np.arange(n)), [T - 1], EQ, order=0, target=goal, name="goal")
    return P


def test_acceleration_minimal_path_is_straight_and_evenly_spaced():
    # endpoints fixed by EQ, boundary velocities free (accelerations only from t=2 on):
    # the minimizer of sum |x_t - 2 x_{t-1} + x_{t-2}|^2 is the evenly spaced line.
    T, n = 40, 3
    start, goal = np.array([0.0, 1.0, -1.0]), np.array([2.0, -1.0, 0.5])
    P = KOMOProblem(T=T, n=n, prefix=np.zeros((2, n)), tau=0.1)
    P.add(JointState(np.arange(n)), np.arange(2, T), SOS, order=2, name="acc")
    P.add(JointState(np.arange(n)), [0], EQ, target=start, name="start")
    P.add(JointState(np.arange(n)), [T - 1], EQ, target=goal, name="goal")
    res = solve(P.nlp())
    assert res.feasible and res.status == "converged"
    X = res.x.reshape(T, n)
    line = start + np.linspace(0.0, 1.0, T)[:, None] * (goal - start)
    np.testing.assert_allclose(X, line, atol=1e-5)


def test_rest_to_rest_path_is_symmetric_and_monotone():
    T, n = 30, 2
    start, goal = np.zeros(n), np.array([1.0, -2.0])
    res = solve(_straight_line_problem(T, n, start, goal).nlp())
    assert res.feasible
    X = res.x.reshape(T, n)
    s = X / goal  # every coordinate follows the same time law (a straight line in space)
    np.testing.assert_allclose(s[:, 0], s[:, 1], atol=1e-6)
    assert np.all(np.diff(s[:, 0]) > -1e-9)


def test_long_path_uses_banded_solver_and_matches_dense():
    T, n = 150, 3
    start, goal = np.zeros(n), np.array([1.0, 2.0, 2.4])
    P = _straight_line_problem(T, n, start, goal)
    # a pull beyond the upper limit in the middle makes the limits active
    P.add(JointState(np.arange(n)), [T // 2], SOS, scale=10.0, target=[3.0, 3.0, 3.0], name="pull")
    P.add(JointLimits(np.arange(n), -0.2, 2.5), slice(None), INEQ, name="limits")
    nlp = P.nlp()
    _, J = nlp.evaluate(nlp.initial())
    assert half_bandwidth(J) <= 3 * n - 1
    assert StructureCache().choose(J) == "banded"
    res = solve(nlp)
    assert res.feasible
    X = res.x.reshape(T, n)
    assert X.max() <= 2.5 + 1e-3 and X.min() >= -0.2 - 1e-3
    assert X.max() > 2.45  # the limit is active
    for method in ("dense", "sparse"):
        other = solve(nlp, options=SolverOptions(linear_solver=method))
        assert other.feasible
        np.testing.assert_allclose(res.x, other.x, atol=1e-4)


def test_bad_terms_rejected():
    P = KOMOProblem(T=3, n=1, prefix=np.zeros((1, 1)))
    with pytest.raises(ValueError):
        P.add(JointState([0]), [5])
    with pytest.raises(ValueError):
        P.add(JointState([0]), [0], order=2)


def test_vertical_approach_clearance_stops_below_an_overhang():
    """The lift before a place clears the neighbours' tops, but not into a board that
    overhangs the place: a post going onto a low board under a higher one."""
    from hybrid.motion.phases import approach_height as _clearance

    # bodies: 0 the post being placed (r 0.05, h 0.2) at z 0.92; 1 a neighbour post
    # beside it (top 1.02); 2 a board above the place (underside 1.24) rotated 90 deg
    half = np.array([[0.05, 0.05, 0.1], [0.05, 0.05, 0.1], [0.3, 0.05, 0.01]])
    rad = np.linalg.norm(half[:, :2], axis=1)
    P = np.array([[0.0, 0.0, 0.92], [0.15, 0.0, 0.92], [0.0, 0.0, 1.25]])
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    R = np.stack([np.eye(3), np.eye(3), rz])
    p = P[0]
    free = _clearance(P[:2], R[:2], half[:2], rad[:2], 0, p, 0.05)
    assert free == pytest.approx(1.02 - 0.82 + 0.03)  # the neighbour's top, plus margin
    capped = _clearance(P, R, half, rad, 0, p, 0.05)
    assert capped == pytest.approx(1.24 - 1.02 - 0.01)  # up to 1 cm under the board
    # the same board turned along x and moved 0.2 m in y no longer covers the place
    P2 = P.copy()
    P2[2, 1] = 0.2
    assert _clearance(P2, np.stack([np.eye(3)] * 3), half, rad, 0, p, 0.05) == pytest.approx(
        1.24 + 0.02 - 0.82 + 0.03)  # a near neighbour then: its top is cleared


def test_schedule_lets_an_arriving_object_touch_its_end_neighbours_only():
    """Level 1 packs posts side by side with no gap: while the second post arrives it may
    touch the first (margin 0, as a supporter), but not before its arrival, and a post
    farther away keeps the collision margin."""
    from hybrid.komo.collisions import Body
    from hybrid.motion.manip import PickPlace, build_schedule

    eye = np.eye(3)
    bodies = [Body("side", "box", (1.0, 1.0, 0.04), eye, np.array([-1.0, 0.0, 0.58]), fixed=True),
              Body("target", "box", (1.0, 1.0, 0.04), eye, np.array([1.0, 0.0, 0.58]), fixed=True),
              Body("c1", "cylinder", (0.05, 0.2), eye, np.array([-1.0, 0.2, 0.7])),
              Body("c2", "cylinder", (0.05, 0.2), eye, np.array([-1.0, -0.2, 0.7])),
              Body("c3", "cylinder", (0.05, 0.2), eye, np.array([-1.0, 0.0, 0.7]))]
    ops = [PickPlace("c1", "side", "target", eye, np.array([1.0, 0.0, 0.7])),
           PickPlace("c3", "side", "target", eye, np.array([1.4, 0.0, 0.7])),  # far from c1
           PickPlace("c2", "side", "target", eye, np.array([1.1, 0.0, 0.7]))]  # touching c1
    steps, k = 8, 2
    S = build_schedule(bodies, ops, 6 * steps, k, steps)
    c1, c3 = 2, 4
    tp = 6 * steps - 1 + k  # c2's release slice (row)
    arrive = np.flatnonzero(S.contact[:, c1])
    assert arrive.min() == tp - steps // 4 and arrive.max() == tp
    assert not S.contact[:, c3].any()  # 0.3 m from c1 and c2: never in contact
    assert S.contact[tp, 1]  # (the supporter, as before)
