"""Grasps (hybrid.motion.grasps): the finite set per shape, the order level 2 tries
them in, the scene's ``grasps`` field, the validator's grasp contact for a side grasp,
and the shelf demo where only a side grasp reaches an object under a low board."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid.errors import SceneError
from hybrid.motion.grasps import Grasp, assignments, candidates, expand, infer, overhung
from hybrid.validation_robot import check_robot_path
from hybrid.world import load_robot, load_scene
from hybrid.world.rotations import matrix_to_quat, rot_z

ROOT = Path(__file__).resolve().parents[2]


def test_each_grasp_has_its_approach_face_and_bound():
    half = np.array([0.05, 0.1, 0.15])
    R = rot_z(np.pi / 2)  # the object's x axis along world y
    top = Grasp("top")
    assert top.approach(R).tolist() == [0.0, 0.0, -1.0]
    assert top.reach(half) == 0.15 and top.lateral(half) == pytest.approx(0.0125)
    # from the +x side the hand comes in along -x of the object: world -y here
    assert np.allclose(Grasp("side+x").approach(R), [0.0, -1.0, 0.0])
    assert np.allclose(Grasp("side-y").approach(R), [-1.0, 0.0, 0.0])
    assert Grasp("side+x").reach(half) == 0.05 and Grasp("side+y").reach(half) == 0.1
    # the face a +-x grasp holds is y by z: a quarter of min(0.1, 0.15)
    assert Grasp("side-x").lateral(half) == pytest.approx(0.025)
    assert Grasp("side+y").lateral(half) == pytest.approx(0.0125)
    # a tilted object: the side approach stays horizontal
    c, s = np.cos(0.3), np.sin(0.3)
    tilt = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    a = Grasp("side-x").approach(tilt)
    assert a[2] == 0.0 and np.linalg.norm(a) == pytest.approx(1.0)


def _poses(*objs):
    P = np.array([p for p, _ in objs], float)
    half = np.array([h for _, h in objs], float)
    return P, np.repeat(np.eye(3)[None], len(objs), axis=0), half


def test_the_top_grasp_only_unless_something_overhangs_and_sides_face_the_robot():
    # a box on a table, a board 4 cm above it (over its footprint), a board 1 m above another
    P, R, half = _poses(([0.8, 0.0, 0.65], [0.03, 0.03, 0.05]), ([0.85, 0.0, 0.75], [0.15, 0.25, 0.01]),
                        ([0.0, 0.5, 0.65], [0.03, 0.03, 0.05]), ([0.0, 0.5, 1.7], [0.2, 0.2, 0.01]))
    assert overhung(P, R, half, 0) and not overhung(P, R, half, 2)
    robot = np.array([-0.1, 0.0])
    assert [g.name for g in candidates(None, P, R, half, 2, robot)] == ["top"]
    got = [g.name for g in candidates(None, P, R, half, 0, robot)]
    # the robot is on the object's -x side: the hand comes from there first, the far side last
    assert got[0] == "side-x" and got[-2] == "side+x" and got[-1] == "top" and len(got) == 5
    assert [g.name for g in candidates(["top", "side"], P, R, half, 0, robot)][:2] == ["top", "side-x"]
    assert [g.name for g in candidates(["side+y"], P, R, half, 0, robot)] == ["side+y"]
    with pytest.raises(ValueError, match="unknown grasp 'under'"):
        expand(["under"])


def test_assignments_are_the_kth_choice_of_each_pick_and_infer_reads_a_keyframe_back():
    t, sx, sy = Grasp("top"), Grasp("side-x"), Grasp("side+y")
    assert assignments([[t], [sx, sy, t]]) == [(t, sx), (t, sy), (t, t)]
    assert assignments([[t], [t]]) == [(t, t)]
    assert len(assignments([[sx, sy, t, sx, sy]], limit=4)) == 4
    assert infer(np.array([0.02, 0.0, -0.999]), np.eye(3)) == t
    assert infer(np.array([0.999, 0.03, 0.0]), np.eye(3)) == sx
    assert infer(np.array([0.0, -1.0, 0.0]), np.eye(3), [t, sx, sy]) == sy


def _scene_file(tmp_path, extra: str) -> Path:
    f = tmp_path / "scene.yaml"
    f.write_text("objects:\n"
                 "  table: {shape: box, size: [1, 1, 0.04], position: [0.6, 0, 0.58], fixed: true}\n"
                 f"  k1: {{shape: box, size: [0.06, 0.06, 0.1], position: [0.6, 0, 0.65]{extra}}}\n")
    return f


def test_declared_grasps_are_read_and_a_bad_name_is_one_message(tmp_path):
    s = load_scene(_scene_file(tmp_path, ", grasps: [side, top]"))
    assert s.objects["k1"].grasps == ("side", "top") and s.objects["table"].grasps is None
    with pytest.raises(SceneError) as e:
        load_scene(_scene_file(tmp_path, ", grasps: [sideways]"))
    msg = str(e.value)
    assert "objects.k1.grasps" in msg and "side+x" in msg and "scene.yaml:3" in msg, msg
    with pytest.raises(SceneError, match="grasps names at least one"):
        load_scene(_scene_file(tmp_path, ", grasps: []"))


def test_a_bad_grasp_name_exits_2_from_the_cli(tmp_path):
    f = _scene_file(tmp_path, ", grasps: [sideways]")
    r = subprocess.run([sys.executable, "-m", "hybrid", "plan", str(ROOT / "pddl/shelf/domain.pddl"),
                        str(ROOT / "pddl/shelf/shelf-obstacle.pddl"), "--scene", str(f), "--levels", "end"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2, r.stderr
    assert "grasps" in r.stderr and "Traceback" not in r.stderr


def _held_slices(robot, q0, q1, obj_local):
    """Two slices from q0 to q1 with an object held at ``obj_local`` in the gripper frame."""
    from hybrid.world.kinematics import World

    W = World.from_robot(robot, manipulation_frame=False)
    Q = np.vstack([q0, q1])
    K = W.fk(Q, jacobians=False)
    g = W.index[robot.gripper]
    poses = [{"k": [*(K.pos[t, g] + K.rot[t, g] @ obj_local), *matrix_to_quat(K.rot[t, g])]} for t in range(2)]
    return np.hstack([Q, np.zeros((2, 6))]), poses, K.rot[0, g]


def _obj_scene(tmp_path, robot: str, size, at) -> object:
    f = tmp_path / "s.yaml"
    f.write_text(f"robot: {robot}\nobjects:\n  k: {{shape: box, size: {list(size)}, position: {[float(v) for v in at]}, "
                 "fixed: true}\n")
    return load_scene(f)


def test_a_side_grasp_between_the_panda_fingers_passes_and_a_link_through_the_object_fails(tmp_path):
    pytest.importorskip("yourdfpy")
    from hybrid.world import urdf

    if urdf._package_dir("example-robot-data") is None:
        pytest.skip("example-robot-data (the robots extra) not installed")
    robot = load_robot("panda")
    q0 = robot.home().copy()
    q0[[1, 3, 5]] = [0.3, -2.0, 0.7]  # the hand pointing horizontally, fingers closing along world y
    q1 = q0.copy()
    q1[0] += 0.05
    # a 4 cm box between the fingers (8 cm apart), centred on the grasp frame
    Q, poses, Rg = _held_slices(robot, q0, q1, np.zeros(3))
    assert abs(Rg[2, 2]) < 0.05 and abs(Rg[2, 1]) < 1e-4  # z horizontal, the closing axis y horizontal
    scene = _obj_scene(tmp_path, "panda", [0.04, 0.04, 0.06], poses[0]["k"][:3])
    reasons, info = check_robot_path(scene, Q, poses, held=["k", "k"])
    assert reasons == [] and info["pairs_checked"] > 0, reasons
    # a 50 cm bar along the approach, through the hand into the wrist links: only the
    # hand and fingers may touch it
    Q, poses, _ = _held_slices(robot, q0, q1, np.array([0.0, 0.0, -0.2]))
    bar = tmp_path / "bar"
    bar.mkdir()
    scene = _obj_scene(bar, "panda", [0.5, 0.03, 0.03], poses[0]["k"][:3])
    # the bar's long side along the gripper z: rotate the poses so the object frame's x is z
    from hybrid.world.rotations import quat_to_matrix

    poses = [{"k": [*d["k"][:3], *matrix_to_quat(quat_to_matrix(np.asarray(d["k"][3:])) @
                                                  np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]]))]} for d in poses]
    reasons, _ = check_robot_path(scene, Q, poses, held=["k", "k"])
    assert any("robot link panda_link" in r and "k (held) interpenetrate" in r for r in reasons), reasons
    assert not any("panda_leftfinger" in r or "panda_hand " in r for r in reasons), reasons


def test_a_side_grasp_on_the_default_robots_pad_passes_and_the_wrist_through_the_object_fails(tmp_path):
    robot = load_robot("default")
    q0 = robot.home().copy()
    q0[6] -= np.pi / 2  # the wrist pitched up: the pad faces forward, its z horizontal
    q1 = q0.copy()
    q1[0] += 0.05
    half = 0.03
    Q, poses, Rg = _held_slices(robot, q0, q1, np.array([0.0, 0.0, half]))  # the pad on the side face
    assert abs(Rg[2, 2]) < 1e-4
    scene = _obj_scene(tmp_path, "default", [0.06, 0.06, 0.1], poses[0]["k"][:3])
    reasons, _ = check_robot_path(scene, Q, poses, held=["k", "k"])
    assert reasons == [], reasons
    Q, poses, _ = _held_slices(robot, q0, q1, np.array([0.0, 0.0, -0.12]))  # back into the wrist
    (tmp_path / "deep").mkdir()
    scene = _obj_scene(tmp_path / "deep", "default", [0.06, 0.06, 0.1], poses[0]["k"][:3])
    reasons, _ = check_robot_path(scene, Q, poses, held=["k", "k"])
    assert any("robot link wrist and k (held) interpenetrate" in r for r in reasons), reasons


def test_the_shelf_demo_needs_its_side_grasp_and_its_path_validates():
    import hybrid

    dom, prob = ROOT / "pddl/shelf/domain.pddl", ROOT / "pddl/shelf/shelf-obstacle.pddl"
    scene = ROOT / "geometry/shelf-obstacle.yaml"
    sol = hybrid.plan(hybrid.load(dom, prob, scene), levels="path", search="best-first")
    assert sol.feasible
    report = sol.to_json()
    # the first pick of k1 slides it out from under the board; k2 (in the open) and k1 once
    # out (the objective may move it again) are grasped from the top
    phases = report["path"]["phases"]
    k1 = [p["grasp"] for p in phases if p["object"] == "k1"]
    assert k1[:2] == ["side-x", "side-x"] and set(k1[2:]) <= {"top"}, phases
    assert {p["grasp"] for p in phases if p["object"] == "k2"} == {"top"}, phases
    check = hybrid.validate(dom, prob, report, scene)
    assert check.valid, check.reasons
    assert check.checks["path"]["configurations"] > 100 and check.checks["path"]["violations"] == 0


def test_the_shelf_demo_has_no_keyframes_with_only_the_top_grasp(tmp_path):
    import hybrid

    text = (ROOT / "geometry/shelf-obstacle.yaml").read_text()
    k1 = next(line for line in text.splitlines() if line.strip().startswith("k1:"))
    f = tmp_path / "shelf-top.yaml"
    f.write_text(text.replace(k1, k1.rstrip()[:-1] + ", grasps: [top]}"))
    prob = hybrid.load(ROOT / "pddl/shelf/domain.pddl", ROOT / "pddl/shelf/shelf-obstacle.pddl", f)
    sol = hybrid.plan(prob, levels="keyframes", search="best-first")
    assert not sol.feasible
