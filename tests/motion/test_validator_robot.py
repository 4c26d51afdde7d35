"""The validator's robot check (hybrid.validation_robot) on paths built by hand.

Each case is built from forward kinematics of the default robot so the geometry
is known exactly: a link moved 5 mm into an object, two links folded into each
other, a held object carried through a post between two slices, and the grasp
contact that is allowed (the pad on the held object's top face).
"""

from __future__ import annotations

import numpy as np
import pytest

from hybrid.validation_robot import adjacent_frames, check_robot_path
from hybrid.world import load_robot, load_scene
from hybrid.world.kinematics import World
from hybrid.world.rotations import matrix_to_quat

ROBOT = load_robot("default")
WORLD = World.from_robot(ROBOT, manipulation_frame=False)


def _scene(tmp_path, objects: dict[str, str], robot: str = "default"):
    # fixed: the scene check would want every movable object resting on a support
    body = "\n".join(f"  {k}: {v[:-1]}, fixed: true}}" if "fixed" not in v else f"  {k}: {v}"
                     for k, v in objects.items())
    f = tmp_path / "scene.yaml"
    f.write_text(f"robot: {robot}\nobjects:\n{body}\n")
    return load_scene(f)


def _fk(q: np.ndarray):
    return WORLD.fk(np.atleast_2d(q), jacobians=False)


def _link_box(q: np.ndarray, frame: str):
    """World centre, rotation and half extents of the first shape of ``frame``."""
    K = _fk(q)
    i = WORLD.index[frame]
    sh = WORLD.frame(frame).shapes[0]
    R = K.rot[0, i] @ sh.origin.R
    c = K.pos[0, i] + K.rot[0, i] @ sh.origin.t
    return c, R, np.asarray(sh.size) / 2


def _slices(q_rows: np.ndarray, poses: list[dict]) -> tuple[np.ndarray, list[dict]]:
    Q = np.hstack([q_rows, np.zeros((q_rows.shape[0], 6))])  # + the manipulation frame's columns
    return Q, poses


def _pose(p, R=np.eye(3)) -> list[float]:
    return [*np.asarray(p, float), *matrix_to_quat(np.asarray(R, float))]


def test_a_link_moved_5_mm_into_an_object_is_caught_and_1_mm_apart_is_not(tmp_path):
    q = ROBOT.home().copy()
    c, R, h = _link_box(q, "elbow")
    # a block beside the forearm's side face (the elbow frame's y axis is world y at home)
    assert abs(R[1, 1]) == pytest.approx(1.0)
    y_face = c[1] + h[1]
    block = np.array([c[0], y_face + 0.05 + 0.001, c[2]])  # 1 mm clear
    scene = _scene(tmp_path, {"block": f"{{shape: box, size: [0.1, 0.1, 0.1], position: {block.tolist()}}}"})
    poses = [{"block": _pose(block)}] * 2
    Q, _ = _slices(np.vstack([q, q]), poses)
    reasons, info = check_robot_path(scene, Q, poses, held=[None, None])
    assert reasons == [], reasons
    assert info["pairs_checked"] > 0
    moved = q.copy()
    moved[1] += 0.006  # the base (and the whole arm) 6 mm along y: 5 mm into the block
    Q2, _ = _slices(np.vstack([q, moved]), poses)
    reasons, _ = check_robot_path(scene, Q2, poses, held=[None, None])
    assert any("robot link elbow and block interpenetrate" in r for r in reasons), reasons


def test_a_link_link_collision_is_caught(tmp_path):
    scene = _scene(tmp_path, {"far": "{shape: box, size: [0.1, 0.1, 0.1], position: [5, 5, 0.05]}"})
    q = ROBOT.home().copy()
    folded = q.copy()
    folded[4:7] = [-0.4, 2.6, 1.8]  # the hand folded back into the lift's box (about 2 cm deep)
    poses = [{"far": _pose([5, 5, 0.05])}] * 2
    _shaped, adjacent = adjacent_frames(ROBOT)
    assert frozenset(("lift", "gripper")) not in adjacent
    Q, _ = _slices(np.vstack([q, q]), poses)
    assert check_robot_path(scene, Q, poses, held=[None, None])[0] == []
    Q, _ = _slices(np.vstack([q, folded]), poses)
    reasons, _ = check_robot_path(scene, Q, poses, held=[None, None])
    assert any("robot links lift and gripper collide" in r for r in reasons), reasons


def _carry(q0: np.ndarray, q1: np.ndarray, size=(0.1, 0.1, 0.1)):
    """Poses of a block held on the pad (its top face on the gripper frame) at q0, q1."""
    out = []
    K = _fk(np.vstack([q0, q1]))
    g = WORLD.index["gripper"]
    for t in range(2):
        Rg, pg = K.rot[t, g], K.pos[t, g]
        R = Rg @ np.diag([1.0, -1.0, -1.0])  # the block upright: its z against the gripper's
        p = pg + Rg @ np.array([0.0, 0.0, size[2] / 2])
        out.append((p, R))
    return out


def test_the_declared_grasp_contact_is_accepted_and_only_it(tmp_path):
    q0 = ROBOT.home().copy()
    q1 = q0.copy()
    q1[0] += 0.3
    (p0, R0), (p1, R1) = _carry(q0, q1)
    objects = {"block": f"{{shape: box, size: [0.1, 0.1, 0.1], position: {p0.tolist()}}}"}
    poses = [{"block": _pose(p0, R0)}, {"block": _pose(p1, R1)}]
    Q, _ = _slices(np.vstack([q0, q1]), poses)
    scene = _scene(tmp_path, objects)
    reasons, _ = check_robot_path(scene, Q, poses, held=["block", "block"])
    assert reasons == [], reasons
    # the same pad contact with a robot that declares another frame as its grasp contact
    text = (ROBOT.path).read_text().replace("grasp_contact: [gripper]", "grasp_contact: [wrist]")
    (tmp_path / "other.yaml").write_text(text)
    scene2 = _scene(tmp_path, objects, robot=str(tmp_path / "other.yaml"))
    # the pad now 1 mm into the block: allowed only for a grasp-contact frame
    deeper = [{"block": _pose(p - Rg[:, 2] * 0.003, Rg @ np.diag([1.0, -1.0, -1.0]))}
              for (p, _), Rg in zip(((p0, R0), (p1, R1)), _fk(np.vstack([q0, q1])).rot[:, WORLD.index["gripper"]])]
    reasons, _ = check_robot_path(scene2, Q, deeper, held=["block", "block"])
    assert any("robot link gripper and block (held) interpenetrate" in r for r in reasons), reasons
    reasons, _ = check_robot_path(scene, Q, deeper, held=["block", "block"])
    assert reasons == [], reasons


def test_a_held_object_swept_through_a_post_between_slices_is_caught(tmp_path):
    q0 = ROBOT.home().copy()
    q1 = q0.copy()
    q1[0] += 0.4  # 40 cm along x between two slices
    (p0, R0), (p1, R1) = _carry(q0, q1)
    mid = 0.5 * (p0 + p1)
    # a thin post at the block's height, between the two slices, clear of both
    post = [float(mid[0]), float(mid[1]), float(mid[2])]
    objects = {"block": f"{{shape: box, size: [0.1, 0.1, 0.1], position: {p0.tolist()}}}",
               "post": f"{{shape: cylinder, size: [0.02, 0.08], position: {post}, fixed: true}}"}
    scene = _scene(tmp_path, objects)
    poses = [{"block": _pose(p0, R0), "post": _pose(post)}, {"block": _pose(p1, R1), "post": _pose(post)}]
    Q, _ = _slices(np.vstack([q0, q1]), poses)
    reasons, _ = check_robot_path(scene, Q, poses, held=["block", "block"], resolution=1)
    assert reasons == [], "the slices alone are clear"
    reasons, _ = check_robot_path(scene, Q, poses, held=["block", "block"], resolution=5)
    assert any("block (held) and post interpenetrate" in r for r in reasons), reasons


def test_objects_that_move_while_not_held_or_slip_are_caught(tmp_path):
    q0 = ROBOT.home().copy()
    q1 = q0.copy()
    q1[0] += 0.2
    (p0, R0), (p1, R1) = _carry(q0, q1)
    objects = {"block": f"{{shape: box, size: [0.1, 0.1, 0.1], position: {p0.tolist()}}}",
               "other": "{shape: box, size: [0.1, 0.1, 0.1], position: [3, 3, 0.05]}"}
    scene = _scene(tmp_path, objects)
    poses = [{"block": _pose(p0, R0), "other": _pose([3, 3, 0.05])},
             {"block": _pose(p1, R1), "other": _pose([3, 3.5, 0.05])}]  # other teleports 0.5 m
    Q, _ = _slices(np.vstack([q0, q1]), poses)
    reasons, _ = check_robot_path(scene, Q, poses, held=["block", "block"])
    assert any("other moves 500.0 mm while not held" in r for r in reasons), reasons
    slipped = [poses[0], {"block": _pose(p1 + [0, 0, 0.01], R1), "other": _pose([3, 3, 0.05])}]
    reasons, _ = check_robot_path(scene, Q, slipped, held=["block", "block"])
    assert any("block slips 10.0 mm in the gripper" in r for r in reasons), reasons


@pytest.mark.parametrize("bad", ["rows", "nan"])
def test_a_malformed_path_is_one_reason_not_a_crash(tmp_path, bad):
    scene = _scene(tmp_path, {"far": "{shape: box, size: [0.1, 0.1, 0.1], position: [5, 5, 0.05]}"})
    q = np.zeros((2, ROBOT.n + 6))
    poses = [{"far": _pose([5, 5, 0.05])}] * (3 if bad == "rows" else 2)
    if bad == "nan":
        q[1, 0] = np.nan
    reasons, _ = check_robot_path(scene, q, poses)
    assert len(reasons) == 1
