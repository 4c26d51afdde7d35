"""Joint-trajectory export (hybrid.export): the JointTrajectory fields a ROS node
fills, the CSV a simulator reads, and the grasps neither would otherwise carry."""

from __future__ import annotations

import io
import json

import numpy as np

from hybrid.export import Trajectory, to_csv, to_json_trajectory


def _traj() -> Trajectory:
    t = np.array([0.0, 0.5, 1.25, 2.0000000015])
    q = np.arange(8, dtype=float).reshape(4, 2) / 10
    return Trajectory(["base/x", "elbow"], t, q, q * 2, q * 3, [None, "b1", "b1", None])


def test_json_trajectory_has_the_joint_trajectory_fields():
    doc = json.loads(to_json_trajectory(_traj(), {"report": "r.json"}))
    jt = doc["joint_trajectory"]
    assert jt["joint_names"] == ["base/x", "elbow"]
    assert len(jt["points"]) == 4
    p = jt["points"][2]
    assert set(p) == {"positions", "velocities", "accelerations", "time_from_start"}
    assert p["positions"] == [0.4, 0.5] and p["velocities"] == [0.8, 1.0]
    assert jt["points"][2]["time_from_start"] == {"sec": 1, "nanosec": 250_000_000}
    assert jt["points"][3]["time_from_start"] == {"sec": 2, "nanosec": 2}
    assert doc["gripper"] == [
        {"time_from_start": 0.5, "index": 1, "action": "grasp", "object": "b1"},
        {"time_from_start": 2.0000000015, "index": 3, "action": "release", "object": "b1"},
    ]
    assert doc["source"] == {"report": "r.json"}


def test_csv_rows_and_grasp_comments():
    text = to_csv(_traj())
    lines = text.splitlines()
    assert lines[0].startswith("# grasp b1 at 0.500000 s")
    assert lines[1].startswith("# release b1")
    assert lines[2] == "time_from_start,base/x,elbow,base/x.velocity,elbow.velocity"
    data = np.loadtxt(io.StringIO(text), delimiter=",", comments="#", skiprows=3)
    np.testing.assert_allclose(data[:, 0], _traj().t)
    np.testing.assert_allclose(data[:, 1:3], _traj().q)
    np.testing.assert_allclose(data[:, 3:], _traj().qd)


def test_held_object_swapped_in_one_row_is_a_release_then_a_grasp():
    t = np.arange(3.0)
    z = np.zeros((3, 1))
    ev = Trajectory(["j"], t, z, z, z, ["a", "b", None]).gripper_events()
    assert [(e["action"], e["object"], e["index"]) for e in ev] == [
        ("grasp", "a", 0), ("release", "a", 1), ("grasp", "b", 1), ("release", "b", 2)]
