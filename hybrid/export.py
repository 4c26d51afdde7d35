"""A planned path as a joint trajectory a controller or simulator replays (issue 17).

Two formats, both written atomically (:func:`hybrid.io.write_text_atomic`):

``json-trajectory``
    ``{"joint_trajectory": ..., "gripper": [...], "source": ...}`` where
    ``joint_trajectory`` has the fields of ROS 2's ``trajectory_msgs/JointTrajectory``
    (``joint_names``, ``points`` with ``positions``, ``velocities``,
    ``accelerations`` and ``time_from_start`` as ``{"sec", "nanosec"}``), so a node
    can fill the message field by field; a planar base's DOFs are named
    ``base/x``, ``base/y``, ``base/yaw`` like MoveIt's multi-DOF virtual joints.
    ``gripper`` lists when an object is grasped and released: a
    ``JointTrajectory`` has no place for it, and a replay without it drops the tower.
``csv``
    One row per waypoint: ``time_from_start`` (s), the positions, then one
    ``<joint>.velocity`` column per joint; ``#`` comment lines carry the grasps.

Only the robot's joints are exported (the manipulation frame of paper 4.2 is
virtual), at the time stamps level 3 computed within the joints' drive limits
(:mod:`hybrid.motion.timing`).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """The robot's part of a timed path."""

    joint_names: list[str]
    t: np.ndarray  # (T,) s, strictly increasing
    q: np.ndarray  # (T, n)
    qd: np.ndarray  # (T, n)
    qdd: np.ndarray  # (T, n)
    held: list[str | None]  # per waypoint, the object in the gripper

    def gripper_events(self) -> list[dict[str, Any]]:
        """A grasp on the first row an object is held (the pick keyframe, at rest), a release
        on the last (the place keyframe): the rows where the gripper must close and open."""
        out: list[dict[str, Any]] = []
        held = [*self.held, None]  # whatever is held on the last row is released there
        for i in range(len(self.held)):
            before, now, after = held[i - 1] if i else None, held[i], held[i + 1]
            if now is not None and now != before:
                out.append({"time_from_start": float(self.t[i]), "index": i, "action": "grasp", "object": now})
            if now is not None and now != after:
                out.append({"time_from_start": float(self.t[i]), "index": i, "action": "release", "object": now})
        return out


def _stamp(t: float) -> dict[str, int]:
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def to_json_trajectory(tr: Trajectory, source: dict[str, Any] | None = None) -> str:
    points = [{"positions": q, "velocities": v, "accelerations": a, "time_from_start": _stamp(t)}
              for q, v, a, t in zip(tr.q.tolist(), tr.qd.tolist(), tr.qdd.tolist(), tr.t.tolist(), strict=True)]
    doc = {"joint_trajectory": {"joint_names": list(tr.joint_names), "points": points},
           "gripper": tr.gripper_events(), "source": source or {}}
    return json.dumps(doc, indent=1) + "\n"


def to_csv(tr: Trajectory) -> str:
    buf = io.StringIO()
    for e in tr.gripper_events():
        buf.write(f"# {e['action']} {e['object']} at {e['time_from_start']:.6f} s (row {e['index']})\n")
    header = ["time_from_start", *tr.joint_names, *(f"{n}.velocity" for n in tr.joint_names)]
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, np.column_stack([tr.t, tr.q, tr.qd]), delimiter=",", fmt="%.9g")
    return buf.getvalue()


FORMATS = {"json-trajectory": to_json_trajectory, "csv": lambda tr, source=None: to_csv(tr)}


def trajectory_from_report(doc: dict[str, Any], file: Any = None) -> Trajectory | None:
    """The robot's timed path of a report (checked by :func:`hybrid.validation_schema.check_report`
    first, so a tampered report is refused with its field), or None when it has no timed path."""
    from hybrid.validation_schema import ReportDocV2, check_report

    rep = check_report(doc, file=file)
    if not isinstance(rep, ReportDocV2):
        return None
    p = rep.path
    if p is None or p.t is None or p.qd is None or p.qdd is None:
        return None
    cols = list(p.robot_dofs)
    q = np.asarray(p.q, float)
    T = len(q)
    return Trajectory([p.joint_names[c] for c in cols], np.asarray(p.t, float), q[:, cols].reshape(T, len(cols)),
                      np.asarray(p.qd, float).reshape(T, len(cols)), np.asarray(p.qdd, float).reshape(T, len(cols)),
                      list(p.held))
