"""The validator's check of a path with the robot in it (``hybrid validate``).

What a path must satisfy to run on a robot, checked at ``resolution`` x the
path's time resolution, configurations linear in q between slices:

- every robot link (each collision shape of each frame of the robot file) clear of
  every scene object, tables and the held object included, by more than ``tol``
  of penetration; only the *declared grasp contact* (the robot file's
  ``grasp_contact`` frames, by default the gripper frame) may touch the object it
  holds, and the object it is about to grasp or has just released;
- every pair of non-adjacent links clear of each other (adjacent: one frame is
  the nearest shaped ancestor of the other, as in an SRDF's adjacent pairs);
- every pair of objects clear (the held one included), as in the final check;
- a hand with fingers (the robot's ``grasp_width``) holds each object between them,
  a box across two opposite faces (:func:`finger_reasons`);
- objects move only while held, and a held object moves rigidly with the gripper
  (no teleports, no slipping in the hand).

Independence: the link poses are recomputed from the report's q by the one FK of
:mod:`hybrid.world.kinematics` (the one KOMO also uses; the FK itself is checked
against finite differences and a per-configuration 4x4 reference in the tests),
never read from the solver's state, and compared against the poses the report
claims; the shapes and every check here are the validator's own. Between slices
the held object follows the gripper through that FK, instead of being
interpolated as a free body.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

MOVE_TOL = 1e-3  # m: a resting object whose pose changes by more than this moved (the place tolerance)
SLIP_TOL = 1e-3  # m: a held object whose grasp changes by more than this slipped
POSE_TOL = 1e-3  # m: reported link poses must agree with FK of q this well


def _rot(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) -> (..., 3, 3)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


@dataclass(frozen=True)
class _Shape:
    """One collision shape: an fcl geometry shrunk by tol/2 and its bounding radius."""

    name: str
    geom: Any
    radius: float


def _geom(shape: str, size: Sequence[float], shrink: float, vertices: Any = None,
          faces: Any = None) -> tuple[Any, float]:
    import fcl

    if shape == "convex":  # the hull in its bounding box's frame, each extent shrunk by 2 x shrink
        ext = np.asarray(size, float)
        V = np.asarray(vertices, float) * (np.maximum(ext - 2 * shrink, 1e-6) / ext)
        F = np.asarray(faces, np.int64)
        flat = np.hstack([np.full((len(F), 1), 3, np.int64), F]).ravel()
        return fcl.Convex(V, len(F), flat), 0.5 * float(np.linalg.norm(ext))
    if shape == "box":
        s = [max(1e-6, float(v) - 2 * shrink) for v in size]
        return fcl.Box(*s), 0.5 * float(np.linalg.norm(size))
    if shape == "sphere":
        return fcl.Sphere(max(1e-6, float(size[0]) - shrink)), float(size[0])
    r, h = float(size[0]), float(size[1])
    return fcl.Cylinder(max(1e-6, r - shrink), max(1e-6, h - 2 * shrink)), float(np.hypot(r, h / 2))


def adjacent_frames(robot: Any) -> tuple[list[str], set[frozenset[str]]]:
    """Frames that carry shapes, and the adjacent pairs among them (one is the nearest
    shaped ancestor of the other): excluded from self-collision."""
    parent = {j.name: j.parent for j in robot.joints}
    shaped = [j.name for j in robot.joints if j.shapes]
    pairs: set[frozenset[str]] = set()
    for f in shaped:
        p = parent[f]
        while p != "world" and p not in shaped:
            p = parent[p]
        if p != "world":
            pairs.add(frozenset((f, p)))
    return shaped, pairs | set(getattr(robot, "disabled_pairs", ()))


def held_per_slice(names: Sequence[str], P: np.ndarray, declared: Sequence[Any] | None) -> np.ndarray:
    """Index of the held object per slice (-1: none): the report's ``held`` list when
    given, else the object that moves into or out of the slice (older reports)."""
    T = P.shape[0]
    if declared is not None:
        idx = {n: i for i, n in enumerate(names)}
        return np.array([idx.get(h, -1) if isinstance(h, str) else -1 for h in declared], np.int64)
    moved = np.zeros((T, len(names)), bool)
    if T > 1:
        d = np.abs(np.diff(P, axis=0)).max(axis=2) > MOVE_TOL
        moved[1:] |= d
        moved[:-1] |= d
    out = np.full(T, -1, np.int64)
    t, o = np.nonzero(moved)
    out[t] = o
    return out


FINGER_TOL = 1e-3  # m: how far a held object may reach past an open finger (numerical slack)
FACE_TOL_DEG = 2.0  # degrees: a box's face normal and the fingers' closing axis, at most this apart


def finger_reasons(scene: Any, names: Sequence[str], h: np.ndarray, P: np.ndarray, R: np.ndarray,
                   Pg: np.ndarray, Rg: np.ndarray) -> list[str]:
    """For a robot with fingers (``grasp_width``: the gap between them, closing along
    the gripper frame's y): every held object lies between the fingers (its extent
    along y, from its centre's offset, within half the gap each way), and a held box
    is held across two opposite faces (y within :data:`FACE_TOL_DEG` of a face
    normal), not across an edge or a diagonal. One reason per object."""
    width = getattr(scene.robot, "grasp_width", None)
    t = np.flatnonzero(h >= 0)
    if width is None or not t.size:
        return []
    o = h[t]
    y = Rg[t, :, 1]
    ylocal = np.einsum("tji,tj->ti", R[t, o], y)  # the closing axis in the object's frame
    half = np.array([np.asarray(scene.objects[n].extents, float) / 2 for n in names])[o]
    shapes = np.array([scene.objects[n].shape for n in names])[o]
    reach = (np.abs(ylocal) * half).sum(axis=1)  # a box's support along y: sum_k |y_k| h_k
    rnd = np.isin(shapes, ("cylinder", "cup"))
    if rnd.any():  # a cylinder: r across its axis, half its height along it
        ya = np.abs(ylocal[rnd, 2])
        reach[rnd] = half[rnd, 0] * np.sqrt(np.maximum(1 - ya ** 2, 0.0)) + half[rnd, 2] * ya
    sph = shapes == "sphere"
    reach[sph] = half[sph, 0]
    off = np.einsum("tc,tc->t", P[t, o] - Pg[t], y)
    out: list[str] = []
    wide = np.abs(off) + reach > width / 2 + FINGER_TOL
    boxy = np.isin(shapes, ("box", "bin"))
    skew = boxy & (np.abs(ylocal).max(axis=1) < np.cos(np.radians(FACE_TOL_DEG)))
    for bad, say in ((wide, "reaches past the open fingers"), (skew, "is held across an edge")):
        seen: set[int] = set()
        for k in np.flatnonzero(bad).tolist():  # one reason per object, not per slice
            if int(o[k]) in seen:
                continue
            seen.add(int(o[k]))
            if say.startswith("reaches"):
                out.append(f"path slice {int(t[k])}: held {names[o[k]]} {say}: {2 * reach[k] * 1000:.1f} mm across "
                           f"them, {abs(off[k]) * 1000:.1f} mm off centre, in a {width * 1000:.0f} mm opening")
            else:
                ang = np.degrees(np.arccos(min(float(np.abs(ylocal[k]).max()), 1.0)))
                out.append(f"path slice {int(t[k])}: held {names[o[k]]} {say}: the fingers close "
                           f"{ang:.1f} degrees off its nearest face normal")
    return out


def check_robot_path(scene: Any, q: np.ndarray, poses: Sequence[Mapping[str, Any]],
                     held: Sequence[Any] | None = None, resolution: int = 5,
                     tol: float = 2e-3, max_reasons: int = 20) -> tuple[list[str], dict[str, Any]]:
    """Links, link pairs, objects and the held object along a path (see the module)."""
    import fcl

    from hybrid.world.kinematics import World

    robot = scene.robot
    world = World.from_robot(robot, manipulation_frame=False)
    q = np.asarray(q, float)
    reasons: list[str] = []
    if q.ndim != 2 or q.shape[0] != len(poses) or q.shape[1] < world.n:
        return [(f"path q must be T x (at least {world.n}) numbers with one row per pose slice, "
                f"got {q.shape} for {len(poses)} slices")], {}
    if not np.all(np.isfinite(q)):
        return ["path q has non-finite numbers"], {}
    Q = q[:, :world.n]
    names = sorted(scene.objects)
    T, O = len(poses), len(names)
    P = np.empty((T, O, 3))
    Rq = np.empty((T, O, 4))
    for t, d in enumerate(poses):
        for i, n in enumerate(names):
            o = scene.objects[n]
            v = np.asarray(d.get(n, np.r_[o.position, o.quaternion]), float)
            if v.shape != (7,) or not np.all(np.isfinite(v)):
                return [f"path slice {t}: pose of {n} must be 7 finite numbers"], {}
            P[t, i], Rq[t, i] = v[:3], v[3:]
    R = _rot(Rq)
    h = held_per_slice(names, P, held)
    gname = robot.gripper
    K = world.fk(Q, jacobians=False)
    g = world.index[gname]
    Pg, Rg = K.pos[:, g], K.rot[:, g]
    # reported link poses against FK of q
    worst = 0.0
    for f in world.names:
        key = f"robot/{f}"
        if poses and key in poses[0]:
            rep = np.array([np.asarray(d.get(key, np.full(7, np.nan)), float)[:3] for d in poses])
            worst = max(worst, float(np.nanmax(np.abs(rep - K.pos[:, world.index[f]]))))
    if worst > POSE_TOL:
        reasons.append(f"the reported robot link poses disagree with forward kinematics of q "
                       f"by {worst * 1000:.1f} mm")
    # objects move only while held; a held object keeps its grasp
    rel_p = np.einsum("tji,tj->ti", Rg, P[np.arange(T), np.maximum(h, 0)] - Pg)
    for t in range(T - 1):
        moved = np.abs(P[t + 1] - P[t]).max(axis=1) > MOVE_TOL
        for i in np.flatnonzero(moved).tolist():
            if not (h[t] == i and h[t + 1] == i):
                reasons.append(f"path step {t}: {names[i]} moves "
                               f"{np.linalg.norm(P[t + 1, i] - P[t, i]) * 1000:.1f} mm while not held")
        if h[t] >= 0 and h[t] == h[t + 1]:
            slip = float(np.linalg.norm(rel_p[t + 1] - rel_p[t]))
            if slip > SLIP_TOL:
                reasons.append(f"path step {t}: {names[h[t]]} slips {slip * 1000:.1f} mm in the gripper")
        if len(reasons) > max_reasons:
            return reasons, {"configurations": 0}
    reasons += finger_reasons(scene, names, h, P, R, Pg, Rg)
    # sub-slice configurations, linear in q; the held object follows the gripper
    s = np.arange(resolution) / resolution
    if T > 1:
        Qs = (Q[:-1, None] + s[None, :, None] * (Q[1:] - Q[:-1])[:, None]).reshape(-1, world.n)
        Qs = np.vstack([Qs, Q[-1:]])
        src = np.r_[np.repeat(np.arange(T - 1), resolution), T - 1]  # the slice each config starts from
    else:
        Qs, src = Q, np.zeros(1, np.int64)
    Ks = world.fk(Qs, jacobians=False)
    B = Qs.shape[0]
    OP = P[src].copy()
    OR = R[src].copy()
    hs = h[src]
    # a sub-slice belongs to the held run only when both ends are held (the release
    # and grasp moments sit at slices)
    nxt = h[np.minimum(src + 1, T - 1)]
    hs = np.where(nxt == hs, hs, -1)
    b = np.flatnonzero(hs >= 0)
    if b.size:
        Rgs, Pgs = Ks.rot[b, g], Ks.pos[b, g]
        Rg0, Pg0 = Rg[src[b]], Pg[src[b]]
        o = hs[b]
        rel_R = np.einsum("bji,bjk->bik", Rg0, R[src[b], o])
        rel_t = np.einsum("bji,bj->bi", Rg0, P[src[b], o] - Pg0)
        OR[b, o] = Rgs @ rel_R
        OP[b, o] = Pgs + np.einsum("bij,bj->bi", Rgs, rel_t)
    # shapes
    shrink = tol / 2
    _shaped, adjacent = adjacent_frames(robot)
    links: list[tuple[str, int, Any, np.ndarray, np.ndarray, float]] = []
    for j in robot.joints:
        for k, sh in enumerate(j.shapes):
            geom, rad = _geom(sh.shape, sh.size, shrink, sh.vertices, sh.faces)
            links.append((j.name, world.index[j.name], geom, np.asarray(sh.origin.R, float),
                          np.asarray(sh.origin.t, float), rad))
    from hybrid.validation import object_geometry  # every shape kind (a bin's walls, a mesh's hull)

    obj_geom = [object_geometry(scene.objects[n], shrink) for n in names]
    grasp = set(robot.contact_frames)
    # the object each slice may touch with the grasp links: held, about to be, just released
    near = np.stack([h[src], h[np.minimum(src + 1, T - 1)], h[np.maximum(src - 1, 0)]], 1)
    LR = np.stack([Ks.rot[:, fi] @ oR for (_, fi, _, oR, _, _) in links], 1) if links else np.zeros((B, 0, 3, 3))
    LP = np.stack([Ks.pos[:, fi] + Ks.rot[:, fi] @ ot for (_, fi, _, _, ot, _) in links], 1) \
        if links else np.zeros((B, 0, 3))
    lrad = np.array([lk[5] for lk in links])
    orad = np.array([r for _, r in obj_geom])
    found: list[str] = []
    first: dict[str, float] = {}

    def collide(g1: Any, R1: np.ndarray, p1: np.ndarray, g2: Any, R2: np.ndarray, p2: np.ndarray) -> bool:
        a = fcl.CollisionObject(g1, fcl.Transform(R1, p1))
        c = fcl.CollisionObject(g2, fcl.Transform(R2, p2))
        return bool(fcl.collide(a, c, fcl.CollisionRequest(), fcl.CollisionResult()))

    def step_of(bi: int) -> float:
        return float(src[bi]) + (float(s[bi % resolution]) if bi < B - 1 or T == 1 else 0.0)

    def report(what: str, bi: int | np.integer) -> None:
        if what not in first:
            first[what] = step_of(int(bi))
            found.append(what)

    checked_pairs = 0
    # links x objects
    if links:
        d = np.linalg.norm(LP[:, :, None] - OP[:, None], axis=3)
        cand = d < lrad[None, :, None] + orad[None, None, :]
        for bi, li, oi in zip(*np.nonzero(cand)):
            lname = links[li][0]
            if lname in grasp and oi in near[bi]:
                continue
            checked_pairs += 1
            if collide(links[li][2], LR[bi, li], LP[bi, li], obj_geom[oi][0], OR[bi, oi], OP[bi, oi]):
                who = f"robot link {lname} and {names[oi]}" + (" (held)" if hs[bi] == oi else "")
                report(f"{who} interpenetrate (by more than {tol * 1000:.0f} mm)", bi)
        # link pairs, non-adjacent
        for a in range(len(links)):
            for c in range(a + 1, len(links)):
                fa, fc = links[a][0], links[c][0]
                if fa == fc or frozenset((fa, fc)) in adjacent:
                    continue
                dd = np.linalg.norm(LP[:, a] - LP[:, c], axis=1)
                for bi in np.flatnonzero(dd < lrad[a] + lrad[c]):
                    checked_pairs += 1
                    if collide(links[a][2], LR[bi, a], LP[bi, a], links[c][2], LR[bi, c], LP[bi, c]):
                        report(f"robot links {fa} and {fc} collide", bi)
    # objects x objects (resting pairs do not move: only configurations where one is held)
    for bi in np.flatnonzero(hs >= 0):
        o = int(hs[bi])
        dd = np.linalg.norm(OP[bi] - OP[bi, o], axis=1)
        for oi in np.flatnonzero(dd < orad + orad[o]):
            if oi == o:
                continue
            checked_pairs += 1
            if collide(obj_geom[o][0], OR[bi, o], OP[bi, o], obj_geom[oi][0], OR[bi, oi], OP[bi, oi]):
                report(f"{names[o]} (held) and {names[oi]} interpenetrate (by more than "
                       f"{tol * 1000:.0f} mm)", bi)
    for what in found[:max_reasons]:
        reasons.append(f"path step {first[what]:.2f}: {what}")
    return reasons, {"configurations": int(B), "pairs_checked": int(checked_pairs),
                     "link_pose_error_m": worst, "violations": len(found)}
