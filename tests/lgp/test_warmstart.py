"""The convex warm start: feasible for the support constraints, same QP as cvxpy."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid.komo.nlp import INEQ
from hybrid.lgp.level1.solve import Level1Options, solve_end_state
from hybrid.lgp.level1.starts import naive_start, random_start
from hybrid.lgp.level1.warmstart import (
    linearized_qp,
    solve_qp_clarabel,
    warm_start,
    warm_start_qp_cvxpy,
)
from hybrid.objectives.tower import TowerObjective
from tests.objectives.helpers import structure
from tests.objectives.test_tower import STRUCTS


# box-box separations are not concave in the positions (a box's support function
# turns with the centre line), so their linearization is not conservative: only
# structures whose separations involve a disc have the exact-feasibility property
@pytest.mark.parametrize("name", sorted(set(STRUCTS) - {"boards-side-by-side"}))
def test_warm_start_satisfies_support_constraints(name):
    sup, geo = STRUCTS[name]
    nlp = TowerObjective().build(structure(sup), geo)
    rng = np.random.default_rng(2)
    for x0 in [naive_start(nlp.space)] + [random_start(nlp.space, rng) for _ in range(3)]:
        phi0, _ = nlp.evaluate(x0)
        ws = warm_start(nlp, x0)
        assert ws.status == "Solved"
        phi, _ = nlp.evaluate(ws.x)
        lo, hi = nlp.row_slices["support"][0]
        assert phi[lo:hi].max() <= 1e-6  # linear with yaw fixed: exactly feasible
        # separation between discs is linearized conservatively
        ineq = nlp.types == INEQ
        assert phi[ineq].max() <= max(1e-6, 0.0)
        # yaw columns untouched
        yc = nlp.space.col[:, 2][nlp.space.col[:, 2] >= 0]
        np.testing.assert_array_equal(ws.x[yc], x0[yc])
        del phi0


def test_clarabel_qp_equals_cvxpy_qp():
    sup, geo = STRUCTS["mixed"]
    nlp = TowerObjective().build(structure(sup), geo)
    qp = linearized_qp(nlp, naive_start(nlp.space))
    z1, status, _ = solve_qp_clarabel(qp)
    z2 = warm_start_qp_cvxpy(qp)
    assert status == "Solved"
    obj = lambda z: 0.5 * z @ (qp.P @ z) + qp.q @ z
    assert obj(z1) == pytest.approx(obj(z2), abs=1e-6)
    np.testing.assert_allclose(z1, z2, atol=1e-3)


def test_warm_start_pushes_posts_toward_the_extreme_points():
    sup, geo = STRUCTS["board-on-two-cylinders"]
    nlp = TowerObjective().build(structure(sup), geo)
    x0 = naive_start(nlp.space)
    ws = warm_start(nlp, x0, iterations=3)
    P, yaw = nlp.space.pose_arrays(ws.x)
    i1, i2, ib = (nlp.space.index[k] for k in ("c1", "c2", "b1"))
    c, s = np.cos(yaw[ib]), np.sin(yaw[ib])
    R = np.array([[c, s], [-s, c]])
    b = geo["b1"]
    for i in (i1, i2):  # both posts reach the board's shrunk boundary on some axis
        rel = R @ (P[i, :2] - P[ib, :2])
        assert np.max(np.abs(rel) - np.array([b.hx - 0.05, b.hy - 0.05])) == pytest.approx(0.0, abs=1e-5)


def test_warm_start_switch_gives_the_same_optimum_here():
    sup, geo = STRUCTS["mixed"]
    ks = structure(sup)
    on = solve_end_state(ks, geo, TowerObjective(), Level1Options(warm_start=True))
    off = solve_end_state(ks, geo, TowerObjective(), Level1Options(warm_start=False))
    assert on.feasible and off.feasible
    assert "warm_qp_iterations" in on.terms and "warm_qp_iterations" not in off.terms
    assert on.cost == pytest.approx(off.cost, abs=1e-3)


def test_dense_and_sparse_linearizations_agree(monkeypatch):
    import hybrid.lgp.level1.warmstart as W

    sup, geo = STRUCTS["mixed"]
    nlp = TowerObjective().build(structure(sup), geo)
    x0 = naive_start(nlp.space)
    dense = W.linearized_qp(nlp, x0, relax=1e-3)
    monkeypatch.setattr(W, "DENSE_MAX_DIM", 0)
    sparse = W.linearized_qp(nlp, x0, relax=1e-3)
    for a, b in [(dense.P, sparse.P), (dense.A_in, sparse.A_in), (dense.A_eq, sparse.A_eq)]:
        np.testing.assert_allclose(a.toarray(), b.toarray(), atol=1e-12)
    np.testing.assert_allclose(dense.q, sparse.q, atol=1e-12)
    np.testing.assert_allclose(dense.b_in, sparse.b_in)
