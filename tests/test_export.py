"""Joint-trajectory export (hybrid.export): the JointTrajectory fields a ROS node
fills, the CSV a simulator reads, and the grasps neither would otherwise carry."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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
        {"time_from_start": 1.25, "index": 2, "action": "release", "object": "b1"},
    ]
    assert doc["source"] == {"report": "r.json"}


def test_csv_rows_and_grasp_comments():
    text = to_csv(_traj())
    lines = text.splitlines()
    assert lines[0].startswith("# grasp b1 at 0.500000 s")
    assert lines[1].startswith("# release b1 at 1.250000 s (row 2)")
    assert lines[2] == "time_from_start,base/x,elbow,base/x.velocity,elbow.velocity"
    data = np.loadtxt(io.StringIO(text), delimiter=",", comments="#", skiprows=3)
    np.testing.assert_allclose(data[:, 0], _traj().t)
    np.testing.assert_allclose(data[:, 1:3], _traj().q)
    np.testing.assert_allclose(data[:, 3:], _traj().qd)


def test_grasps_on_the_first_held_row_releases_on_the_last():
    t = np.arange(5.0)
    z = np.zeros((5, 1))
    ev = Trajectory(["j"], t, z, z, z, ["a", "b", None, "c", "c"]).gripper_events()
    assert [(e["action"], e["object"], e["index"]) for e in ev] == [
        ("grasp", "a", 0), ("release", "a", 0), ("grasp", "b", 1), ("release", "b", 1),
        ("grasp", "c", 3), ("release", "c", 4)]


# ----------------------------------------------------------------------------- the CLI

ROOT = Path(__file__).resolve().parents[1]


def _hybrid(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hybrid", *args], check=False, capture_output=True, text=True,
                          cwd=ROOT, timeout=600)


@pytest.fixture(scope="module")
def tower_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "tower-6.json"
    r = _hybrid("plan", "pddl/tower/domain.pddl", "pddl/tower/tower-6-s0.pddl", "--scene",
                "geometry/tower-6-s0.yaml", "--levels", "path", "--json", str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    return out


def test_export_json_trajectory_is_the_reports_robot_path(tower_report, tmp_path):
    out = tmp_path / "traj.json"
    r = _hybrid("export", str(tower_report), "--format", "json-trajectory", "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    rep = json.loads(tower_report.read_text())
    p = rep["path"]
    jt = doc["joint_trajectory"]
    assert jt["joint_names"] == [p["joint_names"][c] for c in p["robot_dofs"]]
    assert not any(n.startswith("manip") for n in jt["joint_names"])
    assert len(jt["points"]) == len(p["q"])
    q = np.asarray(p["q"])[:, p["robot_dofs"]]
    np.testing.assert_allclose([pt["positions"] for pt in jt["points"]], q)
    t = [pt["time_from_start"]["sec"] + 1e-9 * pt["time_from_start"]["nanosec"] for pt in jt["points"]]
    np.testing.assert_allclose(t, p["t"], atol=1e-9)
    assert np.all(np.diff(t) > 0)
    grasps = [e for e in doc["gripper"] if e["action"] == "grasp"]
    picks = [a for a in rep["plan"] if a.startswith("(pick")]
    assert len(grasps) == len(picks) and len(doc["gripper"]) == 2 * len(picks)


def test_export_csv_and_the_refusals(tower_report, tmp_path):
    r = _hybrid("export", str(tower_report), "--format", "csv")
    assert r.returncode == 0, r.stderr
    rows = [line for line in r.stdout.splitlines() if not line.startswith("#")]
    assert rows[0].startswith("time_from_start,base/x,base/y,base/yaw,lift")
    data = np.loadtxt(rows[1:], delimiter=",")
    rep = json.loads(tower_report.read_text())
    assert data.shape == (len(rep["path"]["q"]), 1 + 2 * len(rep["path"]["robot_dofs"]))
    # never over the input
    r = _hybrid("export", str(tower_report), "--out", str(tower_report))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    # an untimed or pathless report: one message, exit 2
    rep["path"]["t"] = rep["path"]["qd"] = rep["path"]["qdd"] = None
    bad = tmp_path / "untimed.json"
    bad.write_text(json.dumps(rep))
    r = _hybrid("export", str(bad))
    assert r.returncode == 2 and "no timed path" in r.stderr and "Traceback" not in r.stderr
    # time running backwards is a tampered report
    rep = json.loads(tower_report.read_text())
    rep["path"]["t"][3] = rep["path"]["t"][1]
    bad.write_text(json.dumps(rep))
    r = _hybrid("export", str(bad))
    assert r.returncode == 2 and "path.t" in r.stderr, r.stderr
