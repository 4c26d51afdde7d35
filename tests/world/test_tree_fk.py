"""The one FK on kinematic *trees*: two arms on one torso (and two Pandas side by
side), through ``World.fk`` (collision queries, the validator) and ``Chain``
(KOMO features) alike, against central finite differences and an independent
per-configuration 4x4 implementation."""

from __future__ import annotations

import importlib.util
import textwrap

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hybrid.komo.world_features import FramePose, RelativePose
from hybrid.world import load_robot
from hybrid.world.kinematics import MANIP, Chain, Frame, World
from hybrid.world.urdf import _package_dir

H = 1e-6


def _rot(rng):
    return Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()


def two_arm_world(rng) -> World:
    """A planar base, a torso yaw, and two 3-joint arms (coordinate axes of both signs,
    as URDF arms have, and one oblique axis), a manipulation frame under the left hand,
    and static frames (a table with a cup, a fixed chain of two frames)."""
    lim1, z1 = np.array([[-3.0, 3.0]]), np.zeros(1)

    def rev(name, parent, axis):
        return Frame(name, parent, "revolute", axis=np.asarray(axis, float), origin_R=_rot(rng),
                     origin_t=rng.normal(size=3) * 0.3, limits=lim1, home=z1)

    fr = [
        Frame("table", None, "fixed", origin_t=np.array([1.0, 0.0, 0.5])),
        Frame("cup", "table", "fixed", origin_R=_rot(rng), origin_t=np.array([0.1, 0.2, 0.05])),
        Frame("base", None, "planar", limits=np.array([[-3.0, 3.0]] * 3), home=np.zeros(3)),
        rev("torso", "base", [0, 0, 1]),
        rev("l1", "torso", [0, 1, 0]), rev("l2", "l1", [0, 0, -1]), rev("l3", "l2", [1, 0, 0]),
        Frame("lhand", "l3", "fixed", origin_R=_rot(rng), origin_t=np.array([0.0, 0.0, 0.1])),
        rev("r1", "torso", [0, -1, 0]), rev("r2", "r1", [-1, 0, 0]), rev("r3", "r2", [0.6, 0.0, 0.8]),
        Frame("rhand", "r3", "fixed", origin_R=_rot(rng), origin_t=np.array([0.0, 0.0, 0.1])),
        Frame(MANIP, "lhand", "free", limits=np.array([[-3.0, 3.0]] * 6), home=np.zeros(6), kind="virtual"),
        Frame("post", "table", "fixed", origin_t=np.array([0.0, 0.0, 0.3])),
    ]
    return World(tuple(fr))


def _reference(world: World, q: np.ndarray, name: str) -> np.ndarray:
    """Pose of one frame by walking to the root with 4x4 matrices (no shared code)."""
    T = np.eye(4)
    f = world.frame(name)
    while True:
        sl = world.joint_slices.get(f.name)
        qj = q[sl] if sl is not None else np.zeros(0)
        O = np.eye(4)
        O[:3, :3], O[:3, 3] = f.origin_R, f.origin_t
        J = np.eye(4)
        if f.joint == "revolute":
            J[:3, :3] = Rotation.from_rotvec(np.asarray(f.axis) / np.linalg.norm(f.axis) * qj[0]).as_matrix()
        elif f.joint == "planar":
            J[:3, :3] = Rotation.from_euler("z", qj[2]).as_matrix()
            J[:2, 3] = qj[:2]
        elif f.joint == "free":
            J[:3, :3] = Rotation.from_rotvec(qj[3:]).as_matrix()
            J[:3, 3] = qj[:3]
        T = O @ J @ T
        if f.parent is None:
            return T
        f = world.frame(f.parent)


@pytest.fixture(scope="module")
def case():
    rng = np.random.default_rng(3)
    w = two_arm_world(rng)
    Q = rng.uniform(-1.5, 1.5, size=(5, w.n))
    return w, Q, w.fk(Q)


def test_tree_poses_match_reference(case):
    w, Q, fk = case
    for t in range(len(Q)):
        for name in w.names:
            ref = _reference(w, Q[t], name)
            np.testing.assert_allclose(fk.position(name)[t], ref[:3, 3], atol=1e-12)
            np.testing.assert_allclose(fk.rotation(name)[t], ref[:3, :3], atol=1e-12)


def test_tree_jacobians_match_fd(case):
    w, Q, fk = case
    dp, dR = [], []
    for j in range(w.n):
        e = np.zeros(w.n)
        e[j] = H
        a, b = w.fk(Q + e, jacobians=False), w.fk(Q - e, jacobians=False)
        dp.append((a.pos - b.pos) / (2 * H))
        dR.append((a.rot - b.rot) / (2 * H))
    dp, dR = np.stack(dp, -1), np.stack(dR, -1)  # (T, F, 3, n), (T, F, 3, 3, n)
    np.testing.assert_allclose(fk.Jpos, dp, atol=1e-6)
    # dR = [w]x R  ->  w = vee(dR R^T)
    W = np.einsum("tfijn,tfkj->tfikn", dR, fk.rot)
    omega = np.stack([W[:, :, 2, 1], W[:, :, 0, 2], W[:, :, 1, 0]], axis=2)
    np.testing.assert_allclose(fk.Jang, omega, atol=1e-6)


def test_arms_do_not_share_columns(case):
    """The left hand does not move with the right arm's joints and vice versa; both
    move with the base and torso; static frames do not move at all."""
    w, _, fk = case
    sl = w.joint_slices
    right = np.r_[sl["r1"], sl["r2"], sl["r3"]]
    left = np.r_[sl["l1"], sl["l2"], sl["l3"], sl[MANIP]]
    shared = np.r_[sl["base"], sl["torso"]]
    assert not fk.jpos("lhand")[..., right].any() and not fk.jang("lhand")[..., right].any()
    assert not fk.jpos("rhand")[..., left].any() and not fk.jang("rhand")[..., left].any()
    assert np.abs(fk.jpos("lhand")[..., shared]).max() > 0 and np.abs(fk.jpos("rhand")[..., shared]).max() > 0
    for s in ("table", "cup", "post"):
        assert not fk.jpos(s).any() and not fk.jang(s).any()
    assert set(w.tree.static) == {w.index[s] for s in ("table", "cup", "post")}


def test_chain_of_the_world_is_the_same_fk(case):
    """KOMO's KinState (World.tree) gives the World's poses and, for points on any
    frame of both arms, point and angular Jacobians equal to finite differences."""
    w, Q, fk = case
    K = w.tree.fk(Q)
    np.testing.assert_array_equal(K.p, fk.pos)
    np.testing.assert_array_equal(K.R, fk.rot)
    rng = np.random.default_rng(0)
    for name in ("lhand", "rhand", MANIP, "torso", "cup"):
        f = w.index[name]
        off = rng.normal(size=3) * 0.2
        pts = K.p[:, f] + np.einsum("tij,j->ti", K.R[:, f], off)
        J = K.pos_jac(f, pts)
        num = []
        for j in range(w.n):
            e = np.zeros(w.n)
            e[j] = H
            a, b = w.tree.fk(Q + e), w.tree.fk(Q - e)
            num.append(((a.p[:, f] + a.R[:, f] @ off) - (b.p[:, f] + b.R[:, f] @ off)) / (2 * H))
        np.testing.assert_allclose(J, np.stack(num, -1), atol=1e-6)
        np.testing.assert_array_equal(K.ang_jac(f), fk.jang(name))


DUAL = """\
name: dual
gripper: lhand
joints:
  - {name: base, type: planar, parent: world, limits: [[-3, 3], [-3, 3], [-3.2, 3.2]], home: [0, 0, 0]}
  - {name: torso, type: revolute, parent: base, axis: [0, 0, 1], origin: {xyz: [0, 0, 0.8]},
     limits: [[-3, 3]], home: [0.1]}
  - {name: l1, type: revolute, parent: torso, axis: [0, 1, 0], origin: {xyz: [0, 0.3, 0]},
     limits: [[-3, 3]], home: [0.4], shapes: [{shape: box, size: [0.4, 0.05, 0.05], origin: {xyz: [0.2, 0, 0]}}]}
  - {name: l2, type: revolute, parent: l1, axis: [0, 1, 0], origin: {xyz: [0.4, 0, 0]},
     limits: [[-3, 3]], home: [0.8]}
  - {name: lhand, type: fixed, parent: l2, origin: {xyz: [0.3, 0, 0], rpy: [0, 1.5707963267948966, 0]}}
  - {name: r1, type: revolute, parent: torso, axis: [0, -1, 0], origin: {xyz: [0, -0.3, 0]},
     limits: [[-3, 3]], home: [-0.4], shapes: [{shape: box, size: [0.4, 0.05, 0.05], origin: {xyz: [0.2, 0, 0]}}]}
  - {name: r2, type: revolute, parent: r1, axis: [1, 0, 0], origin: {xyz: [0.4, 0, 0]},
     limits: [[-3, 3]], home: [0.5]}
  - {name: rhand, type: fixed, parent: r2, origin: {xyz: [0.3, 0, 0]}}
"""


def test_dual_arm_robot_file_through_komo_features(tmp_path):
    """A robot file with two arms is one tree for KOMO: pose features of both hands
    and their relative pose have Jacobians equal to finite differences."""
    (tmp_path / "dual.yaml").write_text(textwrap.dedent(DUAL))
    chain = Chain.from_robot(load_robot(tmp_path / "dual.yaml"))
    assert chain.world is not None and chain.names[-1] == MANIP
    rng = np.random.default_rng(1)
    X = chain.home + rng.uniform(-0.6, 0.6, size=(3, chain.n))
    feats = [FramePose(chain, "lhand"), FramePose(chain, "rhand"), FramePose(chain, MANIP),
             RelativePose(chain, "lhand", "rhand")]
    t = np.arange(len(X))
    for ft in feats:
        y, J = ft.evaluate(X, t)
        num = []
        for j in range(chain.n):
            e = np.zeros(chain.n)
            e[j] = H
            num.append((ft.evaluate(X + e, t)[0] - ft.evaluate(X - e, t)[0]) / (2 * H))
        np.testing.assert_allclose(J, np.stack(num, -1), atol=1e-6)
    # and World.fk (collision queries, the validator) reads the same poses
    fk = chain.world.fk(X, jacobians=False)
    np.testing.assert_array_equal(fk.pos, chain.fk(X).p)


@pytest.mark.skipif(_package_dir("example-robot-data") is None or importlib.util.find_spec("yourdfpy") is None,
                    reason="needs the robots extra (pip install -e '.[robots]')")
def test_two_pandas_are_one_tree():
    """Two URDF Pandas on one world (one shifted and turned): each arm's poses in the
    joint tree equal the single-Panda FK moved by its mount, and the Jacobians of the
    joined tree equal finite differences."""
    one = World.from_robot(load_robot("panda"), manipulation_frame=False)
    Rm, tm = Rotation.from_euler("z", 2.0).as_matrix(), np.array([0.0, 1.2, 0.1])
    frames = []
    for pre, (R0, t0) in (("a_", (np.eye(3), np.zeros(3))), ("b_", (Rm, tm))):
        for f in one.frames:
            if f.parent is None:
                frames.append(Frame(pre + f.name, None, f.joint, f.axis, R0 @ f.origin_R, R0 @ f.origin_t + t0,
                                    f.limits, f.home, f.shapes, f.kind))
            else:
                frames.append(Frame(pre + f.name, pre + f.parent, f.joint, f.axis, f.origin_R, f.origin_t,
                                    f.limits, f.home, f.shapes, f.kind))
    two = World(tuple(frames))
    rng = np.random.default_rng(2)
    Qa = np.clip(one.home() + rng.uniform(-0.5, 0.5, (4, one.n)), one.lower, one.upper)
    Qb = np.clip(one.home() + rng.uniform(-0.5, 0.5, (4, one.n)), one.lower, one.upper)
    Q = np.hstack([Qa, Qb])
    fk2, fa, fb = two.fk(Q), one.fk(Qa), one.fk(Qb)
    F = len(one.frames)
    np.testing.assert_allclose(fk2.pos[:, :F], fa.pos, atol=1e-12)
    np.testing.assert_allclose(fk2.pos[:, F:], tm + fb.pos @ Rm.T, atol=1e-12)
    np.testing.assert_allclose(fk2.rot[:, F:], Rm @ fb.rot, atol=1e-12)
    num = np.stack([(two.fk(Q + e, jacobians=False).pos - two.fk(Q - e, jacobians=False).pos) / (2 * H)
                    for e in np.eye(two.n) * H], -1)
    np.testing.assert_allclose(fk2.Jpos, num, atol=1e-6)
    assert not fk2.Jpos[:, :F, :, one.n:].any() and not fk2.Jpos[:, F:, :, :one.n].any()
