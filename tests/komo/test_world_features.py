"""Kinematic features, collisions and the manipulation builder: Jacobians vs central
differences (orders 0, 1, 2), and a one-object pick-and-place that is collision-free."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid.bench._tower_scene import tower_task
from hybrid.komo.collisions import Body, _sat_gap_grad, _sat_lower_bound
from hybrid.komo.kin import MANIP, default_chain
from hybrid.komo.nlp import EQ, INEQ, SOS
from hybrid.komo.problem import KOMOProblem
from hybrid.komo.simple import central_differences
from hybrid.komo.solver import solve
from hybrid.komo.world_features import (
    FrameOrientation,
    FramePose,
    FramePosition,
    RelativePose,
    pose_target,
)
from hybrid.motion.manip import build, build_schedule, interpolate_keyframes, keyframe_guess
from hybrid.world.rotations import rotvec_to_matrix


@pytest.fixture(scope="module")
def chain():
    return default_chain()


def test_fk_jacobians_vs_central_differences(chain):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(3, chain.n))
    K = chain.fk(X)
    off = np.array([0.1, -0.2, 0.3])
    for f in range(len(chain.names)):
        pt = K.p[:, f] + K.R[:, f] @ off
        Jp, Jw = K.pos_jac(f, pt), K.ang_jac(f)
        for c in range(chain.n):
            e = np.zeros(chain.n)
            e[c] = 1e-6
            Kp, Km = chain.fk(X + e), chain.fk(X - e)
            num_p = ((Kp.p[:, f] + Kp.R[:, f] @ off) - (Km.p[:, f] + Km.R[:, f] @ off)) / 2e-6
            dR = (Kp.R[:, f] - Km.R[:, f]) / 2e-6
            W = dR @ np.swapaxes(K.R[:, f], 1, 2)
            num_w = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
            np.testing.assert_allclose(Jp[:, :, c], num_p, atol=1e-7)
            np.testing.assert_allclose(Jw[:, :, c], num_w, atol=1e-7)


def _feature_nlp(chain, feature, order, rng, type_=SOS):
    T = 4
    P = KOMOProblem(T=T, n=chain.n, prefix=0.5 * rng.normal(size=(2, chain.n)), tau=0.5)
    P.add(feature, slice(None), type_, order=order, scale=1.7, target=rng.normal(size=feature.dim))
    return P.nlp()


def _check(nlp, x, atol=1e-6):
    _, J = nlp.evaluate(x)
    num = central_differences(lambda z: nlp.evaluate(z)[0], x, 1e-6)
    np.testing.assert_allclose(J.toarray(), num, atol=atol, rtol=1e-5)
    assert np.abs(num).max() > 1e-3  # not vacuous


KIN_FEATURES = {
    "position": lambda c: FramePosition(c, "wrist", np.array([0.05, 0.02, -0.01])),
    "orientation": lambda c: FrameOrientation(c, MANIP),
    "pose": lambda c: FramePose(c, MANIP),
    "relative_pose": lambda c: RelativePose(c, "shoulder", MANIP),
    "relative_pose_in_hand": lambda c: RelativePose(c, "gripper", MANIP),
}


@pytest.mark.parametrize("order", [0, 1, 2])
@pytest.mark.parametrize("name", sorted(KIN_FEATURES))
def test_kinematic_feature_jacobians(chain, name, order):
    rng = np.random.default_rng(10 + order)
    nlp = _feature_nlp(chain, KIN_FEATURES[name](chain), order, rng)
    _check(nlp, 0.5 * rng.normal(size=nlp.dim))


def test_pose_target_is_the_feature_value(chain):
    rng = np.random.default_rng(2)
    x = rng.normal(size=chain.n)
    K = chain.fk(x[None])
    f = chain.index[MANIP]
    y, _ = FramePose(chain, MANIP).evaluate(x[None], np.zeros(1, int))
    np.testing.assert_allclose(y[0], pose_target(K.R[0, f], K.p[0, f]))


def _collision_setup(chain, held: bool):
    """A cube held in (or next to) the hand, a table and a second cube nearby."""
    from hybrid.komo.collisions import Collisions

    table = Body("table", "box", (1.0, 1.0, 0.04), np.eye(3), np.array([0.6, 0.0, 0.58]), fixed=True)
    c0 = Body("c0", "box", (0.08, 0.08, 0.08), np.eye(3), np.array([0.6, 0.0, 0.64]))
    c1 = Body("c1", "box", (0.1, 0.06, 0.12), rotvec_to_matrix(np.array([0.0, 0.0, 0.3])), np.array([0.7, 0.05, 0.66]))
    bodies = [table, c0, c1]
    T, k = 4, 2
    sched = build_schedule(bodies, [], T, k, 1)
    if held:
        sched.holder[:] = 1
        sched.contact[:, 0] = True
    return Collisions(chain, bodies, sched, margin=0.05, dim=4), bodies


@pytest.mark.parametrize("held", [False, True])
@pytest.mark.parametrize("order", [0, 1, 2])
def test_collision_jacobians(chain, held, order):
    coll, bodies = _collision_setup(chain, held)
    rng = np.random.default_rng(5 + order + 3 * held)
    T = 4
    P = KOMOProblem(T=T, n=chain.n, prefix=np.zeros((2, chain.n)), tau=1.0)
    P.add(coll, slice(None), INEQ, order=order)
    nlp = P.nlp()
    # the gripper hovering around the cubes: the home arm posture, base placed so the hand is above c0
    q = chain.home.copy()
    K = chain.fk(np.r_[q[:0], q][None])
    g = chain.index["gripper"]
    q[0:2] += bodies[1].p[:2] - K.p[0, g, :2]
    q[3] += 0.72 - K.p[0, g, 2]
    mc = chain.manip_columns()
    checked = 0
    for trial in range(3):
        X = q + 0.03 * rng.normal(size=(T, chain.n))
        X[:, mc] = 0.0
        if held:  # the held cube at the hand: m places it 8 cm below the gripper, slightly tilted
            X[:, mc[:3]] = [0.0, 0.0, 0.1 + 0.02 * trial]
            X[:, mc[3:]] = 0.05 * rng.normal(size=(T, 3))
        x = X.ravel()
        P.prefix[:] = X[0]
        phi, J = nlp.evaluate(x)
        num = central_differences(lambda z: nlp.evaluate(z)[0], x, 1e-7)
        num2 = central_differences(lambda z: nlp.evaluate(z)[0], x, 1e-6)
        # compare rows that are smooth here: two step sizes agree (a row at a pair switch or at
        # the SAT/fcl hand-over is only piecewise smooth and FD straddles the kink there)
        ok = np.abs(num - num2).max(axis=1) < 1e-4
        active = ok & (phi > -coll.margin + 1e-9)
        np.testing.assert_allclose(J.toarray()[active], num[active], atol=2e-5, rtol=1e-4)
        checked += int(active.sum())
    assert checked >= 3  # enough smooth active rows were compared


def test_sat_gap_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    for _ in range(20):
        r1 = rng.normal(size=3) * 0.3
        R1 = rotvec_to_matrix(r1)
        c1 = rng.normal(size=3) * 0.05
        R2 = rotvec_to_matrix(rng.normal(size=3) * 0.3)
        c2 = np.array([0.0, 0.0, 0.09]) + rng.normal(size=3) * 0.02
        h1, h2 = np.array([0.04, 0.05, 0.03]), np.array([0.05, 0.04, 0.04])
        gap, gw, gc = _sat_gap_grad(R1[None], c1[None], h1[None], R2[None], c2[None], h2[None])
        def f(w, v, R1=R1, c1=c1, h1=h1, R2=R2, c2=c2, h2=h2):
            return _sat_lower_bound((rotvec_to_matrix(w) @ R1)[None], (c1 + v)[None], h1[None],
                                    R2[None], c2[None], h2[None])[0]
        eps = 1e-7
        nw = [(f(e, 0 * e) - f(-e, 0 * e)) / (2 * eps) for e in np.eye(3) * eps]
        nc = [(f(0 * e, e) - f(0 * e, -e)) / (2 * eps) for e in np.eye(3) * eps]
        assert gap[0] == pytest.approx(f(np.zeros(3), np.zeros(3)))
        np.testing.assert_allclose(gw[0], nw, atol=1e-5)
        np.testing.assert_allclose(gc[0], nc, atol=1e-5)


def test_interpolate_keyframes_hits_every_keyframe():
    start = np.zeros(2)
    K = np.array([[1.0, 0.0], [1.0, 2.0]])
    X = interpolate_keyframes(K, start, 4)
    assert X.shape == (8, 2)
    np.testing.assert_allclose(X[3], K[0])
    np.testing.assert_allclose(X[7], K[1])
    np.testing.assert_allclose(X[1], [0.5, 0.0])


def test_one_object_pick_and_place_full_path(chain):
    bodies, ops = tower_task(1)
    start = chain.home.copy()
    from hybrid.motion.manip import KEYFRAME_OPTIONS, KOMO_OPTIONS

    opts = KOMO_OPTIONS
    kf = build(chain, bodies, ops, start, steps=1, order=1, x_init=keyframe_guess(chain, bodies, ops, start))
    rk = solve(kf.problem.nlp(), options=KEYFRAME_OPTIONS)  # level 2's settings
    assert rk.feasible, rk.status
    S = 10
    mp = build(chain, bodies, ops, start, steps=S, order=2,
               x_init=interpolate_keyframes(rk.x.reshape(2, -1), start, S))
    nlp = mp.problem.nlp()
    res = solve(nlp, options=opts)
    assert res.feasible, res.status
    assert res.max_eq <= 1e-3 and res.max_ineq <= 1e-3
    phi, J = nlp.evaluate(res.x)
    # kinematic switches through the manipulation frame keep the Jacobian banded
    from hybrid.komo.linsolve import StructureCache, half_bandwidth

    assert half_bandwidth(J) <= 3 * chain.n - 1
    assert StructureCache().choose(J) == "banded"
    eq = phi[nlp.types == EQ]
    assert eq.size > 0 and np.abs(eq).max() <= 1e-3  # every equality, not only the reported max
    X = res.x.reshape(mp.problem.T, chain.n)
    # the object ends at its placement: m's pose at the place slice
    K = chain.fk(X)
    f = chain.index[MANIP]
    tp = mp.place_times[0]
    np.testing.assert_allclose(K.p[tp, f], ops[0].p, atol=1e-3)
    # in hand the grasp pose is constant
    mc = chain.manip_columns()
    held = X[mp.grasp_times[0]: tp + 1, mc]
    assert np.abs(held - held[0]).max() <= 1e-3
    # collision-free by brute-force fcl over every pair and slice (no culling)
    dmin, cmin = mp.collisions.min_distances(X, np.arange(mp.problem.T))
    assert dmin.min() >= 0.0, dmin.min()
    assert cmin[np.isfinite(cmin)].min() >= -1e-3
    # the culled check used by the benchmark agrees with brute force
    cd, cc = mp.collisions.clearance(X, np.arange(mp.problem.T))
    assert cd == pytest.approx(min(dmin.min(), mp.collisions.margin), abs=1e-9)
    cm = cmin[np.isfinite(cmin)].min()
    if cm < mp.collisions.contact_margin:  # deeper than the contact slack: the culled check sees it
        assert cc == pytest.approx(cm, abs=1e-9)
    else:
        assert cc >= mp.collisions.contact_margin - 1e-9
    # and the motion really goes somewhere: the cube travels from the side table to the target
    assert np.linalg.norm(K.p[mp.grasp_times[0], f] - K.p[tp, f]) > 0.5


def test_komo_fk_matches_the_shared_world_kinematics(chain):
    """KOMO's chain is the World of the robot compiled: the same poses to the bit, and
    KOMO's per-point Jacobians agree with the World's per-frame ones for every frame."""
    from hybrid.world import load_robot
    from hybrid.world.kinematics import World

    world = World.from_robot(load_robot("default"))
    assert world.names[: len(chain.names)] == chain.names or set(chain.names) <= set(world.names)
    rng = np.random.default_rng(4)
    Q = rng.normal(size=(5, chain.n))
    K, F = chain.fk(Q), world.fk(Q)
    assert chain.world is not None and chain.joints is chain.world.tree.joints
    np.testing.assert_array_equal(K.p, F.pos)
    for name in chain.names:
        f = chain.index[name]
        np.testing.assert_allclose(K.p[:, f], F.position(name), atol=1e-12)
        np.testing.assert_allclose(K.R[:, f], F.rotation(name), atol=1e-12)
        np.testing.assert_allclose(K.pos_jac(f, K.p[:, f]), F.jpos(name), atol=1e-10)
        np.testing.assert_allclose(K.ang_jac(f), F.jang(name), atol=1e-10)


def test_rest_at_switches_ends_each_phase_at_rest(chain):
    from hybrid.motion.manip import KEYFRAME_OPTIONS, KOMO_OPTIONS

    bodies, ops = tower_task(1)
    start = chain.home.copy()
    kf = build(chain, bodies, ops, start, steps=1, order=1, x_init=keyframe_guess(chain, bodies, ops, start))
    rk = solve(kf.problem.nlp(), options=KEYFRAME_OPTIONS)
    S = 6
    mp = build(chain, bodies, ops, start, steps=S, order=2, rest_at_switches=True,
               x_init=interpolate_keyframes(rk.x.reshape(2, -1), start, S))
    res = solve(mp.problem.nlp(), options=KOMO_OPTIONS)
    assert res.feasible, res.status
    X = res.x.reshape(mp.problem.T, chain.n)
    for t in (mp.grasp_times[0], mp.place_times[0]):
        assert np.abs(X[t] - X[t - 1]).max() <= 1e-3
    free = build(chain, bodies, ops, start, steps=S, order=2,
                 x_init=interpolate_keyframes(rk.x.reshape(2, -1), start, S))
    Xf = solve(free.problem.nlp(), options=KOMO_OPTIONS).x.reshape(mp.problem.T, chain.n)
    t = mp.grasp_times[0]
    assert np.abs(Xf[t] - Xf[t - 1]).max() > 1e-2  # without the option the robot moves through the grasp


def test_cached_broadphase_gives_the_uncached_feature(chain):
    """The reused broadphase superset must not change the feature: across moves
    smaller and larger than its slack, values and Jacobians equal a feature that
    recomputes its candidates at every evaluation."""
    bodies, ops = tower_task(4)
    start = chain.home.copy()
    kf = build(chain, bodies, ops, start, steps=1, order=1, x_init=keyframe_guess(chain, bodies, ops, start))
    T = kf.problem.T
    c = kf.collisions
    fresh = type(c)(c.chain, c.bodies, c.schedule, margin=c.margin, broadphase_slack=0.0)
    X0 = kf.problem.initial()
    t = np.arange(T)
    rng = np.random.default_rng(3)
    rebuilt = reused = 0
    for s in [0.0, 0.002, 0.004, 0.01, 0.03, 0.1, 0.3, 0.001]:
        X = X0 + s * rng.normal(size=X0.shape)
        before = c._cache
        y1, J1 = c.evaluate(X, t)
        rebuilt += c._cache is not before
        reused += c._cache is before
        y2, J2 = fresh.evaluate(X, t)
        np.testing.assert_array_equal(y1, y2)
        np.testing.assert_array_equal(J1, J2)
    assert rebuilt >= 2 and reused >= 2  # both paths were exercised
    assert (y1 > -c.margin).any()  # and some slots held real pairs


def test_explicit_cross_products_match_numpy():
    from hybrid.komo.kin import cross, skew_neg_matmul

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(5, 4, 3)), rng.normal(size=(4, 3))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), atol=1e-14)
    p, A = rng.normal(size=(5, 3)), rng.normal(size=(5, 3, 7))
    ref = np.cross(np.swapaxes(A, 1, 2), p[:, None, :])  # column c: a_c x p
    np.testing.assert_allclose(skew_neg_matmul(p, A), np.swapaxes(ref, 1, 2), atol=1e-14)


def test_keyframe_options_match_the_line_search_optimum(chain):
    """Keyframe problems get KEYFRAME_OPTIONS (level 2's call site); the faster settings
    must reach a feasible, collision-free solution of (nearly) the cost the tighter
    line-search settings (the path's KOMO_OPTIONS) reach."""
    from hybrid.motion.manip import KEYFRAME_OPTIONS, KOMO_OPTIONS

    bodies, ops = tower_task(6)
    start = chain.home.copy()
    kf = build(chain, bodies, ops, start, steps=1, order=1, x_init=keyframe_guess(chain, bodies, ops, start))
    assert kf.problem.kind == "keyframes"
    nlp = kf.problem.nlp()
    fast = solve(nlp, options=KEYFRAME_OPTIONS)
    ref = solve(nlp, options=KOMO_OPTIONS)
    assert fast.feasible and ref.feasible
    assert fast.history[0]["rho"] == KEYFRAME_OPTIONS.rho  # the keyframe settings were used
    dmin, cmin = kf.collisions.clearance(fast.x.reshape(kf.problem.T, -1), np.arange(kf.problem.T))
    assert dmin >= kf.collisions.margin - 1e-3 and cmin >= kf.collisions.contact_margin - 1e-3
    assert fast.sos <= ref.sos * 1.01
