"""Batched FK and analytic Jacobians vs central finite differences and an
independent per-configuration implementation (scipy Rotation + 4x4 matrices)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hybrid.world import load_scene
from hybrid.world.kinematics import MANIP, Frame, World
from hybrid.world.rotations import rotvec_left_jacobian, rotvec_to_matrix, skew

REPO = Path(__file__).resolve().parents[2]
H = 1e-6


def _rand_rot(rng):
    return Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()


def every_joint_world(rng) -> World:
    """A tree with every joint type, random origins and axes, and a branch."""
    def ax():
        a = rng.normal(size=3)
        return a / np.linalg.norm(a)
    fr = [
        Frame("base", None, "planar", origin_R=_rand_rot(rng), origin_t=rng.normal(size=3),
              limits=np.array([[-3, 3]] * 3), home=np.zeros(3)),
        Frame("lift", "base", "prismatic", axis=ax(), origin_t=rng.normal(size=3) * 0.3,
              limits=np.array([[-3, 3]]), home=np.zeros(1)),
        Frame("j1", "lift", "revolute", axis=ax(), origin_R=_rand_rot(rng), origin_t=rng.normal(size=3) * 0.3,
              limits=np.array([[-3, 3]]), home=np.zeros(1)),
        Frame("j2", "j1", "revolute", axis=ax(), origin_t=rng.normal(size=3) * 0.3,
              limits=np.array([[-3, 3]]), home=np.zeros(1)),
        Frame("hand", "j2", "fixed", origin_R=_rand_rot(rng), origin_t=rng.normal(size=3) * 0.2),
        Frame("side", "j1", "revolute", axis=ax(), origin_t=rng.normal(size=3) * 0.3,
              limits=np.array([[-3, 3]]), home=np.zeros(1)),
        Frame(MANIP, "hand", "free", origin_R=_rand_rot(rng), origin_t=rng.normal(size=3) * 0.1,
              limits=np.array([[-3, 3]] * 6), home=np.zeros(6)),
        Frame("obj", MANIP, "fixed", origin_R=_rand_rot(rng), origin_t=rng.normal(size=3) * 0.1),
        Frame("table", None, "fixed", origin_t=np.array([1.0, 0, 0.5])),
        Frame("slider", "table", "planar", origin_R=_rand_rot(rng), origin_t=rng.normal(size=3),
              limits=np.array([[-3, 3]] * 3), home=np.zeros(3)),
        Frame("free2", "slider", "free", origin_t=rng.normal(size=3) * 0.1,
              limits=np.array([[-3, 3]] * 6), home=np.zeros(6)),
    ]
    return World(tuple(fr))


def _fd(world, Q, fn):
    """Central differences of fn(fk) (T, ...) w.r.t. every column: (T, ..., n)."""
    cols = []
    for j in range(world.n):
        e = np.zeros(world.n)
        e[j] = H
        cols.append((fn(world.fk(Q + e, jacobians=False)) - fn(world.fk(Q - e, jacobians=False))) / (2 * H))
    return np.stack(cols, axis=-1)


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(7)
    w = every_joint_world(rng)
    Q = rng.uniform(-1.5, 1.5, size=(6, w.n))
    return w, Q, w.fk(Q)


def test_position_jacobian_matches_fd(case):
    w, Q, fk = case
    num = _fd(w, Q, lambda f: f.pos)  # (T, F, 3, n)
    assert fk.Jpos.shape == (len(Q), len(w.frames), 3, w.n)
    np.testing.assert_allclose(fk.Jpos, num, atol=1e-6)


def test_angular_jacobian_matches_fd(case):
    w, Q, fk = case
    dR = _fd(w, Q, lambda f: f.rot)  # (T, F, 3, 3, n)
    # dR/dq_j = [Jang_j]x R
    pred = np.einsum("tfijn,tfjk->tfikn", skew(np.moveaxis(fk.Jang, -1, -2)).transpose(0, 1, 3, 4, 2), fk.rot)
    np.testing.assert_allclose(pred, dR, atol=1e-6)


def test_static_frames_have_zero_jacobians(case):
    w, Q, fk = case
    i = w.index["table"]
    assert np.all(fk.Jpos[:, i] == 0) and np.all(fk.Jang[:, i] == 0)
    np.testing.assert_array_equal(fk.jpos("table"), 0)
    np.testing.assert_array_equal(fk.jpos("obj"), fk.Jpos[:, w.index["obj"]])


def test_relative_pose_jacobians_match_fd(case):
    w, Q, fk = case
    for a, b in [("j1", "obj"), ("slider", "obj"), ("obj", "free2"), ("table", "hand")]:
        p, J = fk.relative_position(a, b)
        np.testing.assert_allclose(J, _fd(w, Q, lambda f, a=a, b=b: f.relative_position(a, b)[0]), atol=1e-6)
        Rrel, Jw = fk.relative_rotation(a, b)
        dR = _fd(w, Q, lambda f, a=a, b=b: f.relative_rotation(a, b)[0])  # (T, 3, 3, n)
        pred = np.einsum("tijn,tjk->tikn", np.moveaxis(skew(np.moveaxis(Jw, -1, 1)), 1, -1), Rrel)
        np.testing.assert_allclose(pred, dR, atol=1e-6)


def test_point_and_vector_jacobians_match_fd(case):
    w, Q, fk = case
    local = np.array([0.1, -0.2, 0.3])
    p, J = fk.point("obj", local)
    np.testing.assert_allclose(J, _fd(w, Q, lambda f: f.point("obj", local)[0]), atol=1e-6)
    np.testing.assert_allclose(fk.point_jacobian("obj", p), J, atol=1e-12)
    v, Jv = fk.vector("free2", np.array([0, 0, 1.0]))
    np.testing.assert_allclose(Jv, _fd(w, Q, lambda f: f.vector("free2", np.array([0, 0, 1.0]))[0]), atol=1e-6)


def _reference_pose(world: World, q: np.ndarray, name: str) -> np.ndarray:
    """Independent per-configuration FK with 4x4 matrices and scipy rotations."""
    sl = {f.name: s for f, s in zip(world.frames, [world.joint_slices.get(f.name) for f in world.frames])}

    def T_of(f):
        O = np.eye(4)
        O[:3, :3], O[:3, 3] = f.origin_R, f.origin_t
        J = np.eye(4)
        v = q[sl[f.name]] if sl[f.name] is not None else None
        if f.joint == "revolute":
            J[:3, :3] = Rotation.from_rotvec(f.axis * v[0]).as_matrix()
        elif f.joint == "prismatic":
            J[:3, 3] = f.axis * v[0]
        elif f.joint == "planar":
            J[:3, :3] = Rotation.from_euler("z", v[2]).as_matrix()
            J[:3, 3] = [v[0], v[1], 0]
        elif f.joint == "free":
            J[:3, :3] = Rotation.from_rotvec(v[3:]).as_matrix()
            J[:3, 3] = v[:3]
        return O @ J

    f = world.frame(name)
    M = T_of(f)
    while f.parent is not None:
        f = world.frame(f.parent)
        M = T_of(f) @ M
    return M


def test_batch_fk_matches_reference(case):
    w, Q, fk = case
    for t in range(len(Q)):
        for name in w.names:
            M = _reference_pose(w, Q[t], name)
            np.testing.assert_allclose(fk.position(name)[t], M[:3, 3], atol=1e-12)
            np.testing.assert_allclose(fk.rotation(name)[t], M[:3, :3], atol=1e-12)


def test_rotvec_small_angle_and_left_jacobian():
    rng = np.random.default_rng(1)
    for scale in (1e-7, 1e-3, 1.0, 3.0):
        r = rng.normal(size=3)
        r *= scale / np.linalg.norm(r)
        np.testing.assert_allclose(rotvec_to_matrix(r), Rotation.from_rotvec(r).as_matrix(), atol=1e-12)
        # d exp(r) = [J_l dr]x exp(r)
        Jl = rotvec_left_jacobian(r)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-6
            dR = (rotvec_to_matrix(r + e) - rotvec_to_matrix(r - e)) / 2e-6
            np.testing.assert_allclose(dR, skew(Jl[:, k]) @ rotvec_to_matrix(r), atol=1e-7)


def test_bad_configuration_shape():
    w = every_joint_world(np.random.default_rng(0))
    with pytest.raises(ValueError, match="columns"):
        w.fk(np.zeros((3, w.n + 1)))


@pytest.fixture(scope="module")
def tower():
    scene = load_scene(REPO / "geometry" / "tower-6-s0.yaml")
    return scene, World.from_scene(scene)


def test_default_robot_layout(tower):
    scene, w = tower
    sl = w.joint_slices
    assert list(sl) == ["base", "lift", "shoulder", "elbow", "wrist", MANIP]
    assert w.n == 3 + 1 + 3 + 6
    assert sl[MANIP] == slice(7, 13)
    assert w.gripper == "gripper"
    assert (w.lower <= w.home()).all() and (w.home() <= w.upper).all()
    fk = w.fk(w.home())
    # home: hand above the table height, pointing down, in front of the base
    g = fk.position("gripper")[0]
    assert 0.75 < g[2] < 1.2
    np.testing.assert_allclose(fk.rotation("gripper")[0][:, 2], [0, 0, -1], atol=1e-3)


def test_default_robot_reaches_both_tables(tower):
    """Driving the base next to each table, the home arm pose puts the hand over it."""
    scene, w = tower
    for table in ("side", "target"):
        o = scene.objects[table]
        q = w.home()
        reach = w.fk(q).position("gripper")[0, 0] - q[0]
        q[0] = o.position[0] - reach  # drive the base
        g = w.fk(q).position("gripper")[0]
        d = o.rotation.T @ (g - o.position)
        assert abs(d[0]) < o.size[0] / 2 and abs(d[1]) < o.size[1] / 2 and g[2] > o.top_z


def test_grasp_reparent_keeps_pose_and_follows_hand(tower):
    scene, w = tower
    rng = np.random.default_rng(3)
    q = w.home() + rng.uniform(-0.2, 0.2, w.n)
    before = w.fk(q)
    for joint in ("fixed", "free"):
        w2, q2 = w.reparent("c1", MANIP, q, joint)
        after = w2.fk(q2)
        for name in w.names:
            np.testing.assert_allclose(after.position(name), before.position(name), atol=1e-12)
            np.testing.assert_allclose(after.rotation(name), before.rotation(name), atol=1e-12)
        # moving the shoulder moves the held object rigidly with the manipulation frame
        q3 = q2.copy()
        q3[w2.joint_slices["shoulder"]] += 0.3
        f3 = w2.fk(q3)
        p, _ = f3.relative_position(MANIP, "c1")
        p0, _ = after.relative_position(MANIP, "c1")
        np.testing.assert_allclose(p, p0, atol=1e-12)
        assert np.linalg.norm(f3.position("c1") - after.position("c1")) > 0.05
        assert w2.frame("c1").parent == MANIP
    assert w2.n == w.n + 6


def test_place_reparent_planar_coordinates(tower):
    scene, w = tower
    q = w.home()
    w2, q2 = w.reparent("c1", "target", q, "planar")  # relative pose kept, expressed as (x, y, yaw)
    c1, tgt = scene.objects["c1"], scene.objects["target"]
    np.testing.assert_allclose(q2[w2.joint_slices["c1"]][:2], (c1.position - tgt.position)[:2], atol=1e-12)
    np.testing.assert_allclose(w2.fk(q2).position("c1")[0], c1.position, atol=1e-12)
    # moving in the planar DOFs keeps the height (contact) and changes x, y, yaw
    q3 = q2.copy()
    q3[w2.joint_slices["c1"]] = [0.1, -0.2, 0.5]
    f = w2.fk(q3)
    np.testing.assert_allclose(f.position("c1")[0], tgt.position + [0.1, -0.2, c1.position[2] - tgt.position[2]], atol=1e-12)
    p, J = f.relative_position("target", "c1")
    np.testing.assert_allclose(J[0][:, w2.joint_slices["c1"]], [[1, 0, 0], [0, 1, 0], [0, 0, 0]], atol=1e-12)
    with pytest.raises(ValueError):
        w2.reparent("target", "c1", q3, "fixed")  # below itself


def test_with_structure_builds_support_tree(tower):
    from hybrid.symbolic.kinematics import KinematicStructure

    scene, w = tower
    q = w.home()
    ks = KinematicStructure(supports={"c1": ("target",), "b1": ("c1", "c2"), "c2": ("target",)},
                            held="b2", movable=frozenset({"c1", "c2", "b1"}),
                            fixed=frozenset({"side", "target"}), objects=tuple(scene.objects))
    w2, q2 = w.with_structure(ks, q)
    assert w2.frame("c1").joint == "planar" and w2.frame("c1").parent == "target"
    assert w2.frame("b1").parent == "c1" and w2.frame("b2").parent == MANIP
    assert w2.n == w.n + 9
    f0, f2 = w.fk(q), w2.fk(q2)
    for name in w.names:
        np.testing.assert_allclose(f2.position(name), f0.position(name), atol=1e-12)
    # Jacobian of b1 (on c1) w.r.t. c1's planar DOFs is the rigid-body one: FD check
    num = _fd(w2, q2[None], lambda f: f.pos)
    np.testing.assert_allclose(w2.fk(q2).Jpos, num, atol=1e-6)
