"""The tower psi: Jacobian, known optima, reward, independent pose checks, SLSQP."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid.komo.nlp import EQ, INEQ, SOS
from hybrid.lgp.level1.solve import Level1Options, solve_end_state
from hybrid.lgp.level1.space import build_space
from hybrid.lgp.level1.starts import naive_start, random_start
from hybrid.objectives import get_objective
from hybrid.objectives.tower import TowerObjective, tower_reward

from .helpers import board, check_poses, cyl, fd_jacobian, structure, table


def _geo(*bodies):
    return {b.name: b for b in (table(), *bodies)}


STRUCTS = {
    "board-on-two-cylinders": (
        {"c1": ("target",), "c2": ("target",), "b1": ("c1", "c2")},
        _geo(cyl("c1", 0), cyl("c2", 1), board("b1", 0.3, 0.6, 2, yaw=0.3)),
    ),
    "boards-on-table-and-board": (
        {"b1": ("target",), "b2": ("b1",), "c1": ("b2",), "c2": ("b2",), "c3": ("b2",)},
        _geo(board("b1", 0.4, 0.7, 0), board("b2", 0.3, 0.5, 1), cyl("c1", 2), cyl("c2", 3), cyl("c3", 4)),
    ),
    "boards-side-by-side": (  # box-box and box-disc separations (the split rows)
        {"b1": ("target",), "b2": ("target",), "c1": ("target",)},
        _geo(board("b1", 0.3, 0.6, 0, yaw=0.2), board("b2", 0.25, 0.5, 1), cyl("c1", 2)),
    ),
    "mixed": (
        {"c1": ("target",), "c2": ("target",), "b1": ("c1", "c2"), "c3": ("b1",), "b2": ("c3",),
         "c4": ("b2",), "b3": ("target",)},
        _geo(cyl("c1", 0), cyl("c2", 1), board("b1", 0.35, 0.6, 2), cyl("c3", 3),
             board("b2", 0.2, 0.3, 4), cyl("c4", 5), board("b3", 0.15, 0.2, 6)),
    ),
}


@pytest.mark.parametrize("name", sorted(STRUCTS))
def test_jacobian_matches_central_differences(name):
    sup, geo = STRUCTS[name]
    ks = structure(sup)
    nlp = TowerObjective().build(ks, geo)
    rng = np.random.default_rng(1)
    buf = np.zeros((len(nlp.types), nlp.dim))
    for _ in range(4):
        x = random_start(nlp.space, rng)
        phi, J = nlp.evaluate(x)
        assert phi.shape == (len(nlp.types),) and J.shape == (len(nlp.types), nlp.dim)
        np.testing.assert_allclose(J.toarray(), fd_jacobian(nlp, x), atol=2e-6, rtol=1e-5)
        phi_d, J_d = nlp.evaluate_dense(x)  # the dense path the SQP uses: the same numbers
        np.testing.assert_array_equal(phi_d, phi)
        np.testing.assert_allclose(J_d, J.toarray(), rtol=0, atol=1e-15)
        # into a reused buffer (the SQP's): the same bits, and the buffer itself returned
        phi_o, J_o = nlp.evaluate_dense(x, out=buf)
        assert J_o is buf
        np.testing.assert_array_equal(phi_o, phi_d)
        np.testing.assert_array_equal(J_o, J_d)
    # every kind of term is present and typed
    assert set(nlp.row_slices) >= {"support", "spread", "center"} or name != "mixed"
    assert (nlp.types == INEQ).any() and (nlp.types == SOS).any() and not (nlp.types == EQ).any()


def test_board_on_two_cylinders_spreads_to_the_shrunk_corners():
    sup, geo = STRUCTS["board-on-two-cylinders"]
    ks = structure(sup)
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options(warm_start=False))
    assert res.feasible, res.status
    b = geo["b1"]
    pb, yb = res.poses["b1"], 2 * math.atan2(res.poses["b1"][6], res.poses["b1"][3])
    c, s = math.cos(yb), math.sin(yb)
    rel = [np.array([[c, s], [-s, c]]) @ (res.poses[k][:2] - pb[:2]) for k in ("c1", "c2")]
    r = 0.05
    corner = np.array([b.hx - r, b.hy - r])
    for v in rel:  # each cylinder at a corner of the board shrunk by its radius
        np.testing.assert_allclose(np.abs(v), corner, atol=1e-3)
    np.testing.assert_allclose(rel[0], -rel[1], atol=1e-3)  # opposite corners
    np.testing.assert_allclose(pb[:2], geo["target"].position[:2], atol=1e-3)  # centred on the table
    # f analytically: spreads below (0.3) and above the table (0.1), z offsets
    d = float(np.hypot(*corner))
    z_c = geo["target"].top_z + 0.1
    dz_board = (z_c + 0.1 + 0.01) - z_c
    dz_table = geo["target"].position[2] - z_c
    f = 2 * (0.3 * (1 - d)) ** 2 + (0.1 * dz_board) ** 2 + 2 * (0.1 * (1 - d)) ** 2 + dz_table ** 2
    assert res.cost == pytest.approx(f, abs=1e-5)
    assert res.reward == pytest.approx(10 * 3 + 0.2 * (1 + 1 + 4))
    assert res.score == pytest.approx(res.reward - res.cost)


def test_one_cylinder_on_a_board_is_centred():
    geo = _geo(board("b1", 0.3, 0.5, 0, yaw=0.7), cyl("c1", 1))
    ks = structure({"b1": ("target",), "c1": ("b1",)})
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options(warm_start=False, start="random", seed=3))
    assert res.feasible
    np.testing.assert_allclose(res.poses["c1"][:2], res.poses["b1"][:2], atol=1e-4)
    np.testing.assert_allclose(res.poses["b1"][:2], geo["target"].position[:2], atol=1e-4)
    assert res.poses["c1"][2] == pytest.approx(geo["target"].top_z + 0.02 + 0.1)


def test_reward_of_hand_built_structures():
    ks = structure({"c1": ("target",), "c2": ("target",), "b1": ("c1", "c2"), "c3": ("b1",)})
    assert tower_reward(ks) == pytest.approx(10 * 4 + 0.2 * (1 + 1 + 4 + 1))
    # a held piece and pieces never placed do not count
    ks2 = structure({"c1": ("target",), "c2": ("side",)}, held="b1", movable={"c1", "b1"})
    assert tower_reward(ks2) == pytest.approx(10 * 2 + 0.2)
    assert tower_reward(structure({}, movable=set())) == 0.0


@pytest.mark.parametrize("name", sorted(STRUCTS))
@pytest.mark.parametrize("warm", [False, True])
def test_end_state_poses_pass_an_independent_check(name, warm):
    sup, geo = STRUCTS[name]
    ks = structure(sup)
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options(warm_start=warm))
    assert res.feasible, res.status
    assert check_poses(ks, geo, res.poses) == []
    assert res.max_ineq <= 1e-3 and res.score == pytest.approx(res.reward - res.cost)


def test_three_cylinders_on_a_small_board_do_not_overlap():
    # the shrunk area is a 0.2 x 0.02 strip: three r=0.05 discs fit only 0.1 apart in a row
    geo = _geo(board("b1", 0.3, 0.12, 0), cyl("c1", 1), cyl("c2", 2), cyl("c3", 3))
    ks = structure({"b1": ("target",), "c1": ("b1",), "c2": ("b1",), "c3": ("b1",)})
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options())
    assert res.feasible
    P = np.array([res.poses[k][:2] for k in ("c1", "c2", "c3")])
    dist = np.linalg.norm(P[:, None] - P[None], axis=2)[np.triu_indices(3, 1)]
    assert dist.min() >= 0.1 - 1e-3
    assert check_poses(ks, geo, res.poses) == []
    # without the separation term two of them overlap (spreading 3 points on a
    # segment pulls two toward one end; the cost is nearly flat there, so how close
    # they get depends on the solver's stopping rule)
    res2 = solve_end_state(ks, geo, TowerObjective(separation=False), Level1Options())
    P2 = np.array([res2.poses[k][:2] for k in ("c1", "c2", "c3")])
    d2 = np.linalg.norm(P2[:, None] - P2[None], axis=2)[np.triu_indices(3, 1)]
    assert d2.min() < 0.1 - 2e-3


def test_too_many_posts_for_a_board_is_infeasible():
    # two r=0.05 cylinders under a 0.12 x 0.1 board cannot be 0.1 apart
    geo = _geo(cyl("c1", 0), cyl("c2", 1), board("b1", 0.12, 0.1, 2))
    ks = structure({"c1": ("target",), "c2": ("target",), "b1": ("c1", "c2")})
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options())
    assert not res.feasible and res.score == float("-inf")
    assert "packing" in res.status and res.iterations == 0  # found structurally
    # the optimizer agrees when the precheck is bypassed
    obj = TowerObjective()
    obj.precheck = lambda space: None
    res2 = solve_end_state(ks, geo, obj, Level1Options())
    assert not res2.feasible and res2.max_ineq > 1e-3


def test_height_mismatch_is_infeasible_without_optimizing():
    geo = _geo(cyl("c1", 0), cyl("c2", 1, h=0.15), board("b1", 0.3, 0.6, 2))
    ks = structure({"c1": ("target",), "c2": ("target",), "b1": ("c1", "c2")})
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options())
    assert not res.feasible and res.iterations == 0
    assert "height mismatch" in res.status and res.score == float("-inf")


def test_held_object_is_not_in_the_end_space():
    geo = _geo(cyl("c1", 0), board("b1", 0.3, 0.6, 1))
    ks = structure({"c1": ("target",)}, held="b1", movable={"c1", "b1"})
    sp_ = build_space(ks, geo)
    assert "b1" not in sp_.names and sp_.ignored == ("b1",)
    res = solve_end_state(ks, geo, TowerObjective(), Level1Options())
    assert res.feasible and "b1" not in res.poses and res.reward == pytest.approx(20.2)


def test_objective_options_change_terms():
    sup, geo = STRUCTS["board-on-two-cylinders"]
    ks = structure(sup)
    base = solve_end_state(ks, geo, get_objective("tower"), Level1Options())
    weak = solve_end_state(ks, geo, get_objective("tower", {"spread_below": "0.0"}), Level1Options())
    assert weak.cost < base.cost  # fewer sos terms weigh in


def _slsqp_best(nlp, starts):
    from scipy.optimize import minimize

    sos, ineq = nlp.types == SOS, nlp.types == INEQ
    best = None
    for x0 in starts:
        def f(x):
            p, J = nlp.evaluate(x)
            return float(p[sos] @ p[sos]), 2 * (J[sos].T @ p[sos])

        cons = {"type": "ineq", "fun": lambda x: -nlp.evaluate(x)[0][ineq],
                "jac": lambda x: -nlp.evaluate(x)[1][ineq].toarray()}
        r = minimize(f, x0, jac=True, constraints=[cons], method="SLSQP",
                     options={"maxiter": 500, "ftol": 1e-12})
        if r.success and (best is None or r.fun < best.fun):
            best = r
    return best


@pytest.mark.parametrize("name", ["board-on-two-cylinders", "boards-on-table-and-board"])
def test_level1_optimum_matches_scipy_slsqp(name):
    sup, geo = STRUCTS[name]
    ks = structure(sup)
    obj = TowerObjective()
    res = solve_end_state(ks, geo, obj, Level1Options(precision="precise"))
    fast = solve_end_state(ks, geo, obj, Level1Options())
    nlp = obj.build(ks, geo)
    rng = np.random.default_rng(0)
    starts = [naive_start(nlp.space)] + [random_start(nlp.space, rng) for _ in range(5)]
    best = _slsqp_best(nlp, starts)
    assert best is not None
    assert res.feasible
    assert res.cost <= best.fun + 1e-5  # level 1 finds the best SLSQP optimum (or better)
    assert res.cost == pytest.approx(best.fun, abs=5e-4)
    assert fast.feasible and fast.cost <= best.fun + 2e-3  # the search-grade default


def test_align_single_all_adds_the_cylinder_offsets():
    geo = _geo(board("b1", 0.3, 0.5, 0), cyl("c1", 1))
    ks = structure({"b1": ("target",), "c1": ("b1",)})
    code = solve_end_state(ks, geo, TowerObjective(), Level1Options())
    prose = solve_end_state(ks, geo, TowerObjective(align_single_all=True), Level1Options())
    # same placement; f grows by the cylinder's constant z offset to the board: (0.1 + 0.01)^2
    np.testing.assert_allclose(prose.poses["c1"][:3], code.poses["c1"][:3], atol=1e-4)
    assert prose.cost - code.cost == pytest.approx(0.11 ** 2, abs=1e-5)


def test_separation_rows_are_the_exact_support_function_split_by_sign():
    """The max over each pair's sign-pattern rows equals s (h_a + h_b - |d|) with the
    exact |.| (computed here independently from corner projections)."""
    from hybrid.lgp.level1.blocks import SeparationBlock

    sup, geo = STRUCTS["boards-side-by-side"]
    ks = structure(sup)
    nlp = TowerObjective().build(ks, geo)
    sp_ = nlp.space
    blk = next(b for b in nlp.blocks if isinstance(b, SeparationBlock))
    assert blk.m == 3 and blk.n_rows == 16 + 4 + 4
    rng = np.random.default_rng(3)
    for _ in range(20):
        P, yaw = sp_.pose_arrays(random_start(sp_, rng))
        phi, _ = blk.evaluate(P, yaw)
        for q in range(blk.m):
            a, b = blk.a[q], blk.b[q]
            d = P[b, :2] - P[a, :2]
            n = d / np.linalg.norm(d)

            def h(i, n=n, yaw=yaw):
                if sp_.code[i] != 0:
                    return sp_.half[i, 0]
                c, s_ = math.cos(yaw[i]), math.sin(yaw[i])
                u, v = np.array([c, s_]), np.array([-s_, c])
                return sp_.half[i, 0] * abs(n @ u) + sp_.half[i, 1] * abs(n @ v)

            ref = blk.scale * (h(a) + h(b) - np.linalg.norm(d))
            assert phi[blk.pair == q].max() == pytest.approx(ref, rel=1e-6, abs=1e-8)  # |d| is smoothed by 1e-9


def test_untangle_separates_coincident_starts_deterministically():
    from hybrid.lgp.level1.starts import untangle

    sup, geo = STRUCTS["boards-side-by-side"]
    ks = structure(sup)
    nlp = TowerObjective().build(ks, geo)
    sp_ = nlp.space
    P, yaw = sp_.pose_arrays(naive_start(sp_))
    P[:, :2] = P[sp_.index["target"], :2]  # everything at one point
    x = sp_.to_x(P, yaw)
    x1, x2 = untangle(nlp, sp_, x), untangle(nlp, sp_, x)
    np.testing.assert_array_equal(x1, x2)
    P1, _ = sp_.pose_arrays(x1)
    blk = next(b for b in nlp.blocks if b.name == "separation")
    dist = np.hypot(*(P1[blk.b, :2] - P1[blk.a, :2]).T)
    assert dist.min() > 5e-3
    _, J = nlp.evaluate(x1)
    assert np.isfinite(J.toarray()).all() and np.abs(J.toarray()).max() < 1e4


def test_reward_does_not_depend_on_the_hash_seed():
    """The support term summed over a set: as floats its last digit followed the set's
    order, which PYTHONHASHSEED changes (seen in bench medians)."""
    import subprocess
    import sys

    code = ("from tests.objectives.helpers import structure\n"
            "from hybrid.objectives.tower import tower_reward\n"
            "sup = {f'c{i}': ('target',) if i < 7 else (f'c{i-7}', f'c{i-6}', f'c{i-5}') for i in range(40)}\n"
            "print(repr(tower_reward(structure(sup))))\n")
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    outs = {subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                           env={"PYTHONHASHSEED": str(k), "PATH": ""}, check=True).stdout
            for k in range(8)}
    assert len(outs) == 1, outs
