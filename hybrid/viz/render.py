"""A picture of a run (matplotlib, off-screen): `hybrid plan --png`.

Draws every object of the scene at its final pose as shaded 3-D solids, the robot
at the final keyframe (its link shapes by forward kinematics of the report's last
configuration), the gripper's path as a line, and the whole scene in frame (tables
and walls included: a picture that crops them hides where things stand). A plan
that is not feasible gets INFEASIBLE stamped across it, so a failed run never looks
like a success. What is drawn is computed first (:func:`drawing`), so tests can
check it without reading pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

PATH_COLOR = (0.1, 0.45, 0.95)  # the gripper's path (blue)
ROBOT_ALPHA = 0.85


def _rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _box_faces(size, R, p) -> list[np.ndarray]:
    h = np.asarray(size, float) / 2
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    v = c @ R.T + p
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [v[list(f)] for f in idx]


def _cylinder_faces(r, h, R, p, n: int = 24) -> list[np.ndarray]:
    a = np.linspace(0, 2 * np.pi, n + 1)
    ring = np.c_[r * np.cos(a), r * np.sin(a)]
    lo = np.c_[ring, np.full(n + 1, -h / 2)] @ R.T + p
    hi = np.c_[ring, np.full(n + 1, h / 2)] @ R.T + p
    sides = [np.array([lo[i], lo[i + 1], hi[i + 1], hi[i]]) for i in range(n)]
    return sides + [lo[:-1], hi[:-1]]


def _mesh_faces(V, F, R, p) -> list[np.ndarray]:
    """Triangles of a mesh (vertices in the shape's frame) in the world."""
    W = np.asarray(V, float) @ np.asarray(R, float).T + p
    return list(W[np.asarray(F, np.int64)])


def _faces(shape: str, size, R, p, vertices=None, faces=None) -> list[np.ndarray]:
    if shape == "box":
        return _box_faces(size, R, p)
    if shape == "sphere":
        import trimesh

        ico = trimesh.creation.icosphere(subdivisions=1, radius=size[0])
        return _mesh_faces(ico.vertices, ico.faces, R, p)
    if shape == "convex":  # a link's or mesh's hull, in its bounding box's frame
        return _mesh_faces(vertices, faces, R, p)
    return _cylinder_faces(size[0], size[1], R, p)


def _object_faces(obj: Any, R: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
    """A scene object's faces: a mesh as its file's triangles, a bin or cup as its
    floor and walls (the parts it is collided as), every other shape as itself."""
    if obj.shape == "mesh" and getattr(obj, "mesh", None) is not None:
        return _mesh_faces(obj.mesh[0], obj.mesh[1], R, p)
    if obj.shape in ("bin", "cup"):
        out: list[np.ndarray] = []
        for sh in obj.parts():
            out += _faces(sh.shape, sh.size, R @ sh.origin.R, p + R @ sh.origin.t, sh.vertices, sh.faces)
        return out
    return _faces("cylinder" if obj.shape == "cup" else obj.shape, obj.size, R, p)


@dataclass
class Drawing:
    """What the picture shows: faces and their colours, the gripper's path, the box
    the axes span (every object and robot face, and the path, inside it)."""

    faces: list[np.ndarray] = field(default_factory=list)
    colors: list[tuple[float, ...]] = field(default_factory=list)
    robot_faces: int = 0
    gripper_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    lo: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hi: np.ndarray = field(default_factory=lambda: np.ones(3))


def _robot_fk(robot: Any, Q: np.ndarray):  # type: ignore[no-untyped-def]
    from hybrid.world.kinematics import World

    world = World.from_robot(robot, manipulation_frame=False)
    Q = np.atleast_2d(np.asarray(Q, float))
    return world, world.fk(Q[:, : world.n], jacobians=False)


def _motion_q(doc: Mapping[str, Any]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(the final keyframe's configuration, the path's configurations) from a report
    of schema 1 or 2 (both carry ``q``); None where the report has none."""
    path = doc.get("path") or {}
    kf = doc.get("keyframes") or {}
    Qp = np.asarray(path["q"], float) if path.get("q") else None
    final = Qp[-1] if Qp is not None else (np.asarray(kf["q"], float)[-1] if kf.get("q") else None)
    return final, Qp


def drawing(scene: Any, poses: Mapping[str, Any], final_q: np.ndarray | None = None,
            path_q: np.ndarray | None = None) -> Drawing:
    """Objects at ``poses`` (missing ones where the scene puts them), the robot at
    ``final_q`` and the gripper along ``path_q`` (rows of q)."""
    d = Drawing()
    for name, obj in scene.objects.items():
        v = np.asarray(poses.get(name, np.r_[obj.position, obj.quaternion]), float)
        f = _object_faces(obj, _rot(v[3:7]), v[:3])
        color = tuple(obj.color[:3]) if getattr(obj, "color", None) else (0.7, 0.7, 0.7)
        d.faces += f
        d.colors += [(*color, 0.6 if obj.fixed else 1.0)] * len(f)
    robot = getattr(scene, "robot", None)
    if robot is not None:
        q = np.asarray(robot.home(), float) if final_q is None else np.asarray(final_q, float)
        world, K = _robot_fk(robot, q)
        for j in robot.joints:
            fi = world.index[j.name]
            Rf, pf = K.rot[0, fi], K.pos[0, fi]
            for sh in j.shapes:
                R = Rf @ np.asarray(sh.origin.R, float)
                p = pf + Rf @ np.asarray(sh.origin.t, float)
                f = _faces(sh.shape, sh.size, R, p, sh.vertices, sh.faces)
                d.faces += f
                d.colors += [(*sh.color[:3], ROBOT_ALPHA)] * len(f)
                d.robot_faces += len(f)
        if path_q is not None and len(path_q):
            _, Kp = _robot_fk(robot, path_q)
            d.gripper_path = Kp.pos[:, world.index[robot.gripper]]
    pts = np.concatenate([np.concatenate(d.faces), d.gripper_path]) if d.faces else d.gripper_path
    if len(pts) == 0:
        pts = np.zeros((1, 3))
    d.lo, d.hi = pts.min(axis=0), pts.max(axis=0)
    return d


def render_configuration(scene: Any, poses: Mapping[str, Any], path: str | Path, title: str = "",
                         stamp: str | None = None, final_q: np.ndarray | None = None,
                         path_q: np.ndarray | None = None) -> Path:
    """``stamp`` (e.g. "INFEASIBLE") is written across the picture in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from hybrid.io import atomic_write_bytes

    d = drawing(scene, poses, final_q, path_q)
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    # one collection: matplotlib depth-sorts faces within a collection only
    ax.add_collection3d(Poly3DCollection(d.faces, facecolors=d.colors, edgecolors=(0, 0, 0, 0.3),
                                         linewidths=0.3), autolim=False)  # limits: set below
    if len(d.gripper_path):
        g = d.gripper_path
        ax.plot(g[:, 0], g[:, 1], g[:, 2], color=PATH_COLOR, linewidth=1.6, label="gripper path")
        ax.legend(loc="upper left", fontsize=8)
    c = (d.lo + d.hi) / 2
    half = np.maximum((d.hi - d.lo) / 2 * 1.05, 0.05)
    span = float(half[:2].max())  # equal x and y scale; z as tall as it needs
    ax.set_xlim(c[0] - span, c[0] + span)
    ax.set_ylim(c[1] - span, c[1] + span)
    ax.set_zlim(c[2] - half[2], c[2] + half[2])
    ax.set_box_aspect((1, 1, max(0.3, float(half[2] / span))))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if title:
        ax.set_title(title)
    if stamp:
        fig.text(0.5, 0.5, stamp, ha="center", va="center", rotation=30, fontsize=56, color=(0.85, 0.1, 0.1),
                 alpha=0.8, weight="bold")
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def render_report(doc: Mapping[str, Any], scene: Any, path: str | Path) -> Path:
    if scene is None:
        from hybrid.errors import InputError

        raise InputError("--png needs a scene (--scene FILE)", field="png")
    obj = doc.get("objective")
    title = f"{len(doc.get('plan', []))} actions" + (f", objective {obj:.2f}" if obj is not None else "")
    feasible = bool(doc.get("feasible"))
    if not feasible:
        failed = [lv for lv, r in (doc.get("levels") or {}).items() if r is not None and not r.get("feasible")]
        title += f" - {failed[0]} infeasible" if failed else " - no feasible plan"
    final_q, path_q = _motion_q(doc)
    return render_configuration(scene, doc.get("final_poses") or {}, path, title=title,
                                stamp=None if feasible else "INFEASIBLE", final_q=final_q, path_q=path_q)
