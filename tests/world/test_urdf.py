"""Robots from URDF: the Panda of example-robot-data, mounts, convex link hulls, bad input."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("yourdfpy")

from hybrid.errors import SceneError
from hybrid.world import load_robot, load_scene
from hybrid.world import urdf as U

ROOT = Path(__file__).resolve().parents[2]
HAVE_ERD = U._package_dir("example-robot-data") is not None
needs_erd = pytest.mark.skipif(not HAVE_ERD, reason="example-robot-data (the robots extra) not installed")

TABLE = "  table: {shape: box, size: [0.4, 0.4, 0.04], position: [0.5, 0.0, 0.58], fixed: true}\n"


def _scene(tmp_path: Path, robot: str, objects: str = TABLE) -> Path:
    p = tmp_path / "scene.yaml"
    p.write_text(f"robot: {robot}\nobjects:\n{objects}")
    return p


def _urdf(tmp_path: Path, body: str, name: str = "arm.urdf") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


ARM = """\
<robot name="arm">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.03" length="0.4"/></geometry></collision></link>
  <link name="hand">{hand}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" velocity="1.2" effort="1"/></joint>
  <joint name="j2" type="{j2type}"><parent link="upper"/><child link="hand"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="0.7" effort="1"/></joint>
</robot>
"""


def _arm(tmp_path: Path, hand: str = "", j2type: str = "revolute") -> Path:
    return _urdf(tmp_path, ARM.format(hand=hand, j2type=j2type))


# ----------------------------------------------------------------------------- a small URDF


def test_urdf_joints_limits_speeds_and_mount(tmp_path):
    _arm(tmp_path)
    sc = load_scene(_scene(tmp_path, "{urdf: arm.urdf, gripper: hand, base: {fixed: [0.1, 0.2, 0.6, 1.5708]}, "
                                      "home: {j2: 0.5}, acceleration: {j1: 4.0}}"))
    r = sc.robot
    assert [j.name for j in r.joints] == ["base", "upper", "hand"]  # frames named like links
    assert r.n == 2
    up, hand = r.joints[1], r.joints[2]
    assert up.limits.tolist() == [[-1.5, 1.5]] and hand.limits.tolist() == [[-2.0, 2.0]]
    v, a = up.speed_limits()
    assert v.tolist() == [1.2] and a.tolist() == [4.0]
    assert hand.speed_limits()[1].tolist() == [U.DEFAULT_URDF_ACCELERATION["angular"]]
    assert r.home().tolist() == [0.0, 0.5]
    from hybrid.world.kinematics import World

    fk = World.from_robot(r, manipulation_frame=False).fk(np.zeros(2), jacobians=False)
    np.testing.assert_allclose(fk.position("base")[0], [0.1, 0.2, 0.6])
    np.testing.assert_allclose(fk.position("hand")[0], [0.1, 0.2, 1.05])
    np.testing.assert_allclose(fk.rotation("base")[0][:, 0], [0.0, 1.0, 0.0], atol=1e-4)  # yaw 90 deg


def test_planar_lift_base_is_the_default_robots(tmp_path):
    _arm(tmp_path)
    r = load_scene(_scene(tmp_path, "{urdf: arm.urdf, gripper: hand, base: {planar-lift: [0.5, 0.0, 0.3, 0.8]}}")).robot
    assert [j.type for j in r.joints[:2]] == ["planar", "prismatic"] and r.joints[2].parent == "lift"
    assert [j.name for j in r.joints[:3]] == ["mount_base", "lift", "base"]  # the URDF has a link "base"
    assert r.home()[:4].tolist() == [0.5, 0.0, 0.3, 0.8]
    from hybrid.komo.kin import Chain
    from hybrid.motion.phases import lift_column

    assert lift_column(Chain.from_robot(r)) == 3  # level 3's lift-traverse-lower applies


def test_locked_and_mimic_joints_fold_into_fixed_frames(tmp_path):
    body = ARM.format(hand="", j2type="prismatic").replace(
        "</robot>", """<link name="f2"/>
  <joint name="j3" type="prismatic"><parent link="upper"/><child link="f2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 -1 0"/><limit lower="0" upper="0.04" velocity="0.2" effort="1"/><mimic joint="j2"/></joint>
</robot>""")
    _urdf(tmp_path, body)
    r = load_scene(_scene(tmp_path, "{urdf: arm.urdf, gripper: hand, locked: {j2: 0.03}}")).robot
    assert r.n == 1 and r.joints[2].type == "fixed" and r.joints[3].type == "fixed"
    np.testing.assert_allclose(r.joints[2].origin.t, [0.0, 0.03, 0.4])
    np.testing.assert_allclose(r.joints[3].origin.t, [0.0, -0.03, 0.3])  # mimics j2 along -y
    with pytest.raises(SceneError, match="mimics 'j2', which is not locked"):
        load_scene(_scene(tmp_path, "{urdf: arm.urdf, gripper: hand}"))


def test_mesh_link_is_a_convex_hull_in_its_bounding_box(tmp_path):
    import trimesh

    # an L-shaped (non-convex) mesh: its hull, not the mesh, is collided
    m = trimesh.util.concatenate([trimesh.creation.box((0.2, 0.05, 0.05)),
                                  trimesh.creation.box((0.05, 0.2, 0.05), trimesh.transformations.translation_matrix((0.075, 0.075, 0)))])
    m.export(tmp_path / "ell.stl")
    _arm(tmp_path, hand='<collision><origin xyz="0 0 0.1"/><geometry><mesh filename="ell.stl"/></geometry></collision>')
    r = load_scene(_scene(tmp_path, "{urdf: arm.urdf, gripper: hand}")).robot
    sh = r.joints[2].shapes[0]
    assert sh.shape == "convex" and sh.vertices is not None and len(sh.faces) >= 4
    # the hull's vertices sit within its box (the origin is the box's frame)
    assert np.all(np.abs(sh.vertices) <= np.asarray(sh.size) / 2 + 1e-9)
    # the hull in the link frame is the mesh's hull moved by the collision origin
    V = sh.vertices @ sh.origin.R.T + sh.origin.t
    np.testing.assert_allclose(V.min(axis=0), np.array(m.bounds[0]) + [0, 0, 0.1], atol=1e-7)
    np.testing.assert_allclose(V.max(axis=0), np.array(m.bounds[1]) + [0, 0, 0.1], atol=1e-7)
    # fcl distance of the hull to a ball: exact, and through the hull's diagonal (the L's notch is filled)
    import fcl

    from hybrid.world.collision import pair_distance, shape_geometry

    hull = fcl.CollisionObject(shape_geometry(sh), fcl.Transform(sh.origin.R, sh.origin.t))
    ball = fcl.CollisionObject(fcl.Sphere(0.01), fcl.Transform(np.eye(3), np.array([0.3, 0.0, 0.1])))
    d, _, _ = pair_distance(hull, ball)
    assert d == pytest.approx(0.3 - 0.1 - 0.01, abs=1e-6)
    notch = fcl.CollisionObject(fcl.Sphere(0.005), fcl.Transform(np.eye(3), np.array([0.02, 0.03, 0.1])))
    assert pair_distance(hull, notch)[0] < 0  # inside the hull though outside the L
    # exported and drawn as the hull (hybrid.world.meshes), at the shape's origin
    from hybrid.world.meshes import to_trimesh

    tm = to_trimesh(sh)
    assert tm.volume == pytest.approx(m.convex_hull.volume, rel=1e-6)  # (the STL stores float32)
    np.testing.assert_allclose(tm.bounds, np.array(m.bounds) + [0, 0, 0.1], atol=1e-7)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("case, match", [
    ("missing", "URDF file not found"),
    ("malformed", "malformed URDF"),
    ("mesh", "mesh file 'nowhere.stl' not found"),
    ("joint", "type 'floating' is not supported"),
    ("gripper", "gripper 'palm' is not a link"),
])
def test_bad_urdf_is_one_located_error(tmp_path, case, match):
    gripper = "hand"
    if case == "missing":
        pass
    elif case == "malformed":
        _urdf(tmp_path, "<robot name='x'><link name='a'></robot>")
    elif case == "mesh":
        _arm(tmp_path, hand='<collision><geometry><mesh filename="nowhere.stl"/></geometry></collision>')
    elif case == "joint":
        _arm(tmp_path, j2type="floating")
    else:
        _arm(tmp_path)
        gripper = "palm"
    with pytest.raises(SceneError, match=match) as e:
        load_scene(_scene(tmp_path, f"{{urdf: arm.urdf, gripper: {gripper}}}"))
    assert e.value.file is not None and Path(e.value.file).name in ("arm.urdf", "scene.yaml")
    if case in ("mesh", "joint"):
        assert Path(e.value.file).name == "arm.urdf" and e.value.line is not None


def test_bad_urdf_exits_2_from_the_cli(tmp_path):
    import subprocess
    import sys

    _arm(tmp_path, j2type="floating")
    scene = _scene(tmp_path, "{urdf: arm.urdf, gripper: hand}", "  b1: {shape: box, size: [0.05, 0.05, 0.05], "
                   "position: [0.5, 0.0, 0.625]}\n" + TABLE)
    r = subprocess.run([sys.executable, "-m", "hybrid", "check", str(ROOT / "pddl/blocksworld/domain.pddl"),
                        str(ROOT / "pddl/blocksworld/blocks-3.pddl"), "--scene", str(scene)],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert "arm.urdf" in r.stderr and "floating" in r.stderr and "Traceback" not in r.stderr


def test_known_robot_without_the_extra_names_it(monkeypatch, tmp_path):
    monkeypatch.setattr(U, "_package_dir", lambda name: None)
    with pytest.raises(SceneError, match=r"robots extra: pip install -e \"\.\[robots\]\""):
        load_robot("panda")
    monkeypatch.setitem(__import__("sys").modules, "yourdfpy", None)
    _arm(tmp_path)
    with pytest.raises(SceneError, match="needs the robots extra"):
        load_scene(_scene(tmp_path, "{urdf: arm.urdf, gripper: hand}"))


# ----------------------------------------------------------------------------- the Panda


@needs_erd
def test_panda_from_example_robot_data():
    from hybrid.world.kinematics import World

    r = load_robot("panda")
    assert r.n == 7 and r.gripper == "panda_hand_tcp"
    arm = [j for j in r.joints if j.dofs]
    assert [j.limits[0, 1] for j in arm][:2] == [2.8973, 1.7628]
    assert arm[0].velocity.tolist() == [2.175] and arm[0].acceleration.tolist() == [15.0]
    assert frozenset(("panda_link0", "panda_link2")) in r.disabled_pairs  # the SRDF's
    kinds = {s.shape for j in r.joints for s in j.shapes}
    assert kinds == {"convex", "box"}  # link meshes as hulls, the finger pads as URDF boxes
    fk = World.from_robot(r, manipulation_frame=False).fk(r.home(), jacobians=False)
    # the ready pose: the hand points down; the fingers are locked 8 cm apart
    np.testing.assert_allclose(fk.rotation("panda_hand_tcp")[0][:, 2], [0, 0, -1], atol=1e-4)
    gap = np.linalg.norm(fk.position("panda_leftfinger")[0] - fk.position("panda_rightfinger")[0])
    assert gap == pytest.approx(0.08, abs=1e-9)
    # the home pose is free of self-collision (adjacent and SRDF pairs excluded)
    from hybrid.world.collision import CollisionModel

    w = World.from_robot(r, manipulation_frame=False)
    res = CollisionModel(w).signed_distances(w.fk(r.home()), margin=0.0)
    assert len(res) == 0 or res.d.min() >= 0
    # the SRDF's pairs are left out of the filter (without them, more pairs are checked)
    assert len(CollisionModel(w).allowed_pairs()) < len(CollisionModel(World(w.frames)).allowed_pairs())


@needs_erd
def test_scene_overrides_a_known_robots_fields(tmp_path):
    r = load_scene(_scene(tmp_path, "{urdf: panda, base: planar-lift, grasp_depth: -0.01}",
                          "  table: {shape: box, size: [0.4, 0.4, 0.04], position: [1.5, 0.0, 0.58], fixed: true}\n")).robot
    assert r.joints[0].name == "base" and r.grasp_depth == -0.01 and r.gripper == "panda_hand_tcp"


@needs_erd
def test_panda_on_a_table_stacks_blocks_4_and_the_path_validates(tmp_path):
    import hybrid

    d, p = ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl"
    scene = ROOT / "geometry/panda-blocks-4.yaml"
    sol = hybrid.plan(hybrid.load(d, p, scene), levels="path")
    assert sol.feasible
    check = hybrid.validate(d, p, sol.to_json(), scene)
    assert check.valid, check.reasons
    assert check.checks["path"]["pairs_checked"] > 1000 and check.checks["path"]["violations"] == 0
    # the export names the URDF's joints (a JointTrajectory for the real arm), not its links
    from hybrid.export import trajectory_from_report

    tr = trajectory_from_report(sol.to_json())
    assert tr is not None
    assert tr.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert tr.t[-1] > 0 and (tr.t[1:] > tr.t[:-1]).all()
