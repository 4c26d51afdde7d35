"""A picture of a configuration (matplotlib, off-screen): `hybrid plan --png`.

Draws every object of the scene at its final pose as shaded 3-D solids, so a
README can show a built tower and a user can look instead of read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np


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


def render_configuration(scene: Any, poses: Mapping[str, Any], path: str | Path,
                         title: str = "", focus: str | None = "target", stamp: str | None = None) -> Path:
    """``stamp`` (e.g. "INFEASIBLE") is written across the picture in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from hybrid.io import atomic_write_bytes

    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="3d")
    pts = []
    faces_all, colors = [], []
    fc = np.asarray(scene.objects[focus].position[:2]) if focus in scene.objects else None
    for name, obj in scene.objects.items():
        v = np.asarray(poses.get(name, np.r_[obj.position, obj.quaternion]), float)
        R, p = _rot(v[3:7]), v[:3]
        near = fc is None or name == focus or np.linalg.norm(p[:2] - fc) < 0.8
        if not near:  # the side table and what still lies on it: off the picture
            continue
        faces = (_box_faces(obj.size, R, p) if obj.shape == "box"
                 else _cylinder_faces(obj.size[0], obj.size[1], R, p))
        color = tuple(obj.color[:3]) if getattr(obj, "color", None) else (0.7, 0.7, 0.7)
        faces_all += faces
        colors += [(*color, 0.6 if obj.fixed else 1.0)] * len(faces)
        if not obj.fixed:
            pts.append(p)
    # one collection: matplotlib depth-sorts faces within a collection only
    ax.add_collection3d(Poly3DCollection(faces_all, facecolors=colors, edgecolors=(0, 0, 0, 0.3),
                                         linewidths=0.3))
    if focus is not None and focus in scene.objects:
        pts.append(scene.objects[focus].position)
    P = np.array(pts) if pts else np.zeros((1, 3))
    c = P.mean(0)
    span = max(0.6, float(np.ptp(P, axis=0).max()) * 0.7)
    ax.set_xlim(c[0] - span, c[0] + span)
    ax.set_ylim(c[1] - span, c[1] + span)
    ax.set_zlim(max(0.0, c[2] - span), c[2] + span)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if title:
        ax.set_title(title)
    if stamp:
        fig.text(0.5, 0.5, stamp, ha="center", va="center", rotation=30, fontsize=48, color=(0.85, 0.1, 0.1),
                 alpha=0.55, weight="bold")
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
    return render_configuration(scene, doc.get("final_poses") or {}, path, title=title,
                                stamp=None if feasible else "INFEASIBLE")
