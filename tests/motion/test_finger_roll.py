"""A two-finger hand's grasps (hybrid.motion.grasps, hybrid.motion.ik): the roll about
the approach as a discrete choice held by the FrameAxisNormal row, the gripper's
opening, the validator's finger check, and the Panda side-grasp demo."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid.errors import SceneError
from hybrid.komo.front import SolveOptions, solve
from hybrid.komo.kin import Chain
from hybrid.komo.world_features import FrameAxisNormal
from hybrid.motion.grasps import FIT_CLEARANCE, Grasp, candidates, check_declared, finger_choices
from hybrid.motion.manip import KEYFRAME_OPTIONS, PickPlace, build, keyframe_guess
from hybrid.world import load_robot, load_scene
from hybrid.world.rotations import rot_z

ROOT = Path(__file__).resolve().parents[2]


def _needs_panda() -> None:
    pytest.importorskip("yourdfpy")
    from hybrid.world import urdf

    if urdf._package_dir("example-robot-data") is None:
        pytest.skip("example-robot-data (the robots extra) not installed")


def test_the_roll_row_matches_finite_differences():
    chain = Chain.from_robot(load_robot("default"))
    rng = np.random.default_rng(3)
    X = chain.home[None] + 0.3 * rng.standard_normal((4, chain.n))
    normals = rng.standard_normal((6, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    t = np.array([0, 2, 3, 5])
    for axis in (0, 1, 2):
        f = FrameAxisNormal(chain, chain.gripper, normals=normals, axis=axis)
        y, J = f.evaluate(X, t)
        assert y.shape == (4, 1) and J.shape == (4, 1, chain.n)
        R = chain.fk(X).R[:, chain.index[chain.gripper]]
        assert np.allclose(y[:, 0], np.einsum("bc,bc->b", R[:, :, axis], normals[t]))
        eps = 1e-6
        for c in range(chain.n):
            d = np.zeros(chain.n)
            d[c] = eps
            fd = (f.evaluate(X + d, t)[0] - f.evaluate(X - d, t)[0])[:, 0] / (2 * eps)
            assert np.allclose(J[:, 0, c], fd, atol=1e-6), (axis, c)


def test_a_box_has_two_rolls_per_grasp_and_only_those_that_fit():
    half = np.array([0.02, 0.05, 0.07])  # 4 x 10 x 14 cm
    R = rot_z(0.4)
    top = [g.label for g in finger_choices(Grasp("top"), "box", half, R, 0.08)]
    assert top == ["top/x"]  # 10 cm across y does not fit an 8 cm opening
    assert [g.label for g in finger_choices(Grasp("side+y"), "box", half, R, 0.08)] == ["side+y/x"]
    assert finger_choices(Grasp("side+x"), "box", half, R, 0.08) == []  # 10 or 14 cm across
    assert [g.label for g in finger_choices(Grasp("side+x"), "box", half, R, 0.2)] == ["side+x/y", "side+x/z"]
    cube = np.full(3, 0.025)
    assert [g.label for g in finger_choices(Grasp("top"), "box", cube, R, 0.08)] == ["top/x", "top/y"]
    # the fit keeps FIT_CLEARANCE per finger
    assert finger_choices(Grasp("top"), "box", np.full(3, 0.04 - FIT_CLEARANCE + 1e-4), R, 0.08) == []
    # round things: free from the top, across the diameter from the side; a ball any way
    cyl = np.array([0.03, 0.03, 0.05])
    assert finger_choices(Grasp("top"), "cylinder", cyl, R, 0.08) == [Grasp("top")]
    assert finger_choices(Grasp("side-x"), "cup", cyl, R, 0.08) == [Grasp("side-x", "radial")]
    assert finger_choices(Grasp("top"), "cylinder", np.array([0.05, 0.05, 0.05]), R, 0.08) == []
    assert finger_choices(Grasp("side+y"), "sphere", np.full(3, 0.03), R, 0.08) == [Grasp("side+y")]
    # a pad: the grasp as it is
    assert finger_choices(Grasp("top"), "box", half, R, None) == [Grasp("top")]
    # the object's centre stays where both fingers clear it: across them (gripper y) at
    # most half the spare opening less the clearance, along the face the usual quarter
    wide = np.array([0.035, 0.05, 0.05])
    lx, ly = Grasp("top", "x").lateral_xy(wide, 0.08)
    assert lx == pytest.approx(0.25 * 0.035) and ly == pytest.approx(0.5 * (0.08 - 0.07) - FIT_CLEARANCE)
    assert Grasp("top", "x").lateral_xy(wide, None) == (lx, lx)


def test_the_roll_normal_is_the_axis_neither_approached_nor_closed_on():
    R = rot_z(0.3)
    assert np.allclose(Grasp("top", "x").roll_normal(R), R[:, 1])
    assert np.allclose(Grasp("side+x", "y").roll_normal(R), R[:, 2])
    assert np.allclose(Grasp("side-y", "z").roll_normal(R), R[:, 0])
    assert np.allclose(Grasp("side-y", "radial").roll_normal(R), R[:, 2])
    assert Grasp("top").roll_normal(R) is None
    assert Grasp("side+x", "y").label == "side+x/y" and Grasp("top").label == "top"


def test_undeclared_a_box_too_wide_for_the_top_grasp_gets_the_side_grasps_that_fit():
    P = np.array([[0.5, 0.0, 0.65]])
    R = np.eye(3)[None]
    plate = np.array([[0.06, 0.06, 0.02]])  # 12 x 12 x 4 cm: only closing on its 4 cm height fits
    got = [g.label for g in candidates(None, P, R, plate, 0, np.zeros(2), "box", 0.08)]
    assert got and all(g.endswith("/z") and g.startswith("side") for g in got), got
    assert candidates(None, P, R, np.array([[0.1, 0.1, 0.1]]), 0, np.zeros(2), "box", 0.08) == []


def _one_pick(chain: Chain, yaw: float, grasp: Grasp):
    from hybrid.komo.collisions import Body

    table = Body("table", "box", (1.0, 1.0, 0.04), np.eye(3), np.array([0.6, 0.0, 0.58]), fixed=True)
    box = Body("k", "box", (0.05, 0.05, 0.05), rot_z(yaw), np.array([0.6, 0.1, 0.625]))
    bodies = [table, box]
    ops = [PickPlace("k", "table", "table", rot_z(yaw), np.array([0.6, -0.15, 0.625]), grasp)]
    start = chain.home.copy()
    mp = build(chain, bodies, ops, start, steps=1, order=1, x_init=keyframe_guess(chain, bodies, ops, start))
    res = solve(mp.problem.nlp(), options=SolveOptions(al=KEYFRAME_OPTIONS))
    X = res.x.reshape(mp.problem.T, chain.n)
    y = chain.fk(X[:1]).R[0, chain.index[chain.gripper], :, 1]
    return res, y


def test_the_roll_row_turns_the_fingers_onto_a_face_and_without_it_they_stay_across_a_diagonal():
    # the default robot given fingers: its base's yaw turns the hand about a top grasp's
    # approach; the warm start heads the base from pick to place (along -y), so the
    # fingers start 0.6 rad off the box's faces
    chain = Chain.from_robot(load_robot("default"))
    chain.grasp_width = 0.08
    yaw = 0.6
    R = rot_z(yaw)
    res, y = _one_pick(chain, yaw, Grasp("top", "x"))
    assert res.feasible, res.status
    assert abs(float(y @ R[:, 1])) < 2e-3  # closing along the box's x: orthogonal to its y
    assert abs(abs(float(y @ R[:, 0])) - 1.0) < 2e-3
    free, y0 = _one_pick(chain, yaw, Grasp("top"))
    assert free.feasible, free.status
    off = np.degrees(np.arccos(np.abs(R[:, :2].T @ y0).max()))
    assert off > 10.0, off  # nothing else turns the hand: the roll row is what aligns it


def _wide_scene(tmp_path: Path, grasps: str, size: str = "[0.1, 0.1, 0.1]") -> Path:
    f = tmp_path / "s.yaml"
    f.write_text("robot: {urdf: panda, base: {fixed: [-0.12, 0.0, 0.6, 0.0]}}\n"
                 "objects:\n"
                 "  table: {shape: box, size: [0.7, 0.7, 0.04], position: [0.35, 0.1, 0.58], fixed: true}\n"
                 "  tray: {shape: box, size: [0.3, 0.25, 0.04], position: [0.25, -0.4, 0.58], fixed: true}\n"
                 f"  k1: {{shape: box, size: {size}, position: [0.4, 0.05, 0.65]{grasps}}}\n"
                 "  k2: {shape: box, size: [0.05, 0.05, 0.14], position: [0.3, 0.33, 0.67]}\n")
    return f


def test_a_declared_grasp_wider_than_the_fingers_is_one_located_message(tmp_path):
    _needs_panda()
    with pytest.raises(SceneError) as e:
        check_declared(load_scene(_wide_scene(tmp_path, ", grasps: [top, side-x]")))
    msg = str(e.value)
    assert "objects.k1.grasps" in msg and "s.yaml:5" in msg and "0.08 m" in msg and "'top'" in msg, msg
    # `side` is refused only when none of its four sides fits: a 10 x 6 x 10 box fits side+-x (across its 6 cm)
    check_declared(load_scene(_wide_scene(tmp_path, ", grasps: [side]", "[0.1, 0.06, 0.1]")))
    with pytest.raises(SceneError, match="grasp 'side' of 'k1' never fits"):
        check_declared(load_scene(_wide_scene(tmp_path, ", grasps: [side]")))
    r = subprocess.run([sys.executable, "-m", "hybrid", "plan", str(ROOT / "pddl/shelf/domain.pddl"),
                        str(ROOT / "pddl/shelf/shelf-obstacle.pddl"), "--scene",
                        str(_wide_scene(tmp_path, ", grasps: [side-x]")), "--levels", "end"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "never fits between the fingers" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_an_undeclared_object_no_grasp_fits_has_no_keyframes_and_says_why(tmp_path):
    _needs_panda()
    import hybrid

    prob = hybrid.load(ROOT / "pddl/shelf/domain.pddl", ROOT / "pddl/shelf/shelf-obstacle.pddl",
                       _wide_scene(tmp_path, ""))
    sol = hybrid.plan(prob, levels="keyframes", search="best-first")
    assert not sol.feasible
    assert any("no grasp of k1 fits between the fingers" in str(t.get("keyframes", {}).get("status", ""))
               for t in sol.to_json()["tried"]), sol.to_json()["tried"]


def test_the_validator_refuses_a_box_held_across_its_diagonal_or_wider_than_the_fingers(tmp_path):
    _needs_panda()
    from hybrid.validation_robot import check_robot_path
    from hybrid.world.kinematics import World
    from hybrid.world.rotations import matrix_to_quat

    robot = load_robot("panda")
    q0 = robot.home().copy()
    q1 = q0.copy()
    q1[0] += 0.05
    W = World.from_robot(robot, manipulation_frame=False)
    Q = np.vstack([q0, q1])
    K = W.fk(Q, jacobians=False)
    g = W.index[robot.gripper]

    def check(size, turn):
        Rl = rot_z(turn)  # the box's frame in the gripper's: turned about the approach
        poses = [{"k": [*K.pos[t, g], *matrix_to_quat(K.rot[t, g] @ Rl)]} for t in range(2)]
        d = tmp_path / f"{size[1]}-{turn:.3f}"
        d.mkdir()
        (d / "s.yaml").write_text(f"robot: panda\nobjects:\n  k: {{shape: box, size: {list(size)}, "
                                  f"position: {[float(v) for v in poses[0]['k'][:3]]}, fixed: true}}\n")
        reasons, _ = check_robot_path(load_scene(d / "s.yaml"), np.hstack([Q, np.zeros((2, 6))]), poses,
                                      held=["k", "k"])
        return reasons

    assert check([0.05, 0.05, 0.05], 0.0) == []
    bad = check([0.05, 0.05, 0.05], np.pi / 4)  # 7.1 cm across the diagonal fits, but holds two edges
    assert any("held across an edge" in r and "45.0 degrees" in r for r in bad), bad
    wide = check([0.05, 0.09, 0.05], 0.0)
    assert any("reaches past the open fingers" in r and "90.0 mm" in r for r in wide), wide


def test_the_panda_shelf_demo_side_grasps_under_the_board_and_the_path_validates():
    _needs_panda()
    import hybrid

    dom, prob = ROOT / "pddl/shelf/domain.pddl", ROOT / "pddl/shelf/shelf-obstacle.pddl"
    scene = ROOT / "geometry/panda-shelf.yaml"
    sol = hybrid.plan(hybrid.load(dom, prob, scene), levels="path")
    assert sol.feasible, sol.to_json()["tried"]
    report = sol.to_json()
    phases = report["path"]["phases"]
    k1 = {(p["grasp"], p.get("close")) for p in phases if p["object"] == "k1"}
    assert k1 == {("side-x", "y")}, phases  # from the robot's side, the fingers across its faces
    assert {p["grasp"] for p in phases if p["object"] == "k2"} == {"top"}, phases
    check = hybrid.validate(dom, prob, report, scene)
    assert check.valid, check.reasons
    assert check.checks["path"]["pairs_checked"] > 1000 and check.checks["path"]["violations"] == 0
    # the hand is horizontal at k1's grasp, its fingers closing across k1's faces
    chain = Chain.from_robot(load_scene(scene).robot)
    K = chain.fk(np.asarray(sol.keyframes.q, float)[:1])
    Rg = K.R[0, chain.index[chain.gripper]]
    assert abs(Rg[2, 2]) < 1e-3 and abs(abs(Rg[1, 1]) - 1.0) < 1e-3, Rg


def test_side_grasping_the_5cm_cubes_has_no_keyframes_and_the_status_says_what_collides(tmp_path):
    # a horizontal Panda hand holds an object at its wrist's height: the bottom cube's grasp
    # puts the wrist in the table, and places 0.34 m in front of the robot fold the forearm
    # into its base; the status names the pair, not only "stalled"
    _needs_panda()
    import hybrid

    text = (ROOT / "geometry/panda-blocks-4.yaml").read_text()
    f = tmp_path / "side.yaml"
    f.write_text("\n".join(line[:-1] + ", grasps: [side-x]}" if line.lstrip().startswith("b") else line
                           for line in text.splitlines()) + "\n")
    assert load_scene(f).objects["b1"].grasps == ("side-x",)
    d, p = ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl"
    sol = hybrid.plan(hybrid.load(d, p, f), levels="keyframes")
    assert not sol.feasible
    status = sol.keyframes.status if sol.keyframes is not None else sol.to_json()["tried"][0]["keyframes"]["status"]
    assert "violated with side-x/y" in status and "collisions" in status and "panda_link" in status, status


def test_the_panda_shelf_demo_needs_the_retry_seeds_of_the_warm_start(monkeypatch):
    # from the start pose alone the IK of the side grasp under the board misses it (its
    # keyframes stall 7 cm off the grasp); the retry from more seeds finds the posture
    _needs_panda()
    import hybrid
    from hybrid.motion import ik

    dom, prob = ROOT / "pddl/shelf/domain.pddl", ROOT / "pddl/shelf/shelf-obstacle.pddl"
    scene = ROOT / "geometry/panda-shelf.yaml"
    orig = ik.ik_guess
    monkeypatch.setattr(ik, "ik_guess", lambda *a, **k: orig(*a, **{**k, "seeds": 0}))
    assert not hybrid.plan(hybrid.load(dom, prob, scene), levels="keyframes").feasible
    monkeypatch.setattr(ik, "ik_guess", orig)
    assert hybrid.plan(hybrid.load(dom, prob, scene), levels="keyframes").feasible
