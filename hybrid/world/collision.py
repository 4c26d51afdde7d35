"""Collision and signed distance with python-fcl.

Shapes are fcl primitives (Box, Cylinder; a cup is collided as its closed
cylinder) or ``fcl.Convex`` hulls for meshes: fcl's signed distance is exact only
for primitives and convex shapes (it returns 0 for overlapping general meshes),
so nothing here hands fcl a non-convex BVH.

Two fcl facts shape this module: ``setTranslation`` wants numpy float arrays, and
results name *geometries*, not objects, so every shape gets its own geometry
instance and an explicit ``id(geometry) -> shape index`` map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence

import fcl
import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

    from hybrid.world.scene import Scene, ShapeSpec


def fcl_geometry(shape: str, size: Sequence[float]) -> fcl.CollisionGeometry:
    """A fresh fcl geometry (never shared: results are mapped back by identity)."""
    if shape == "box":
        return fcl.Box(float(size[0]), float(size[1]), float(size[2]))
    if shape in ("cylinder", "cup"):
        return fcl.Cylinder(float(size[0]), float(size[1]))
    raise ValueError(f"unknown shape '{shape}'")


def fcl_convex(mesh: "trimesh.Trimesh") -> fcl.Convex:
    """The convex hull of a mesh as ``fcl.Convex`` (signed distance stays exact)."""
    hull = mesh.convex_hull
    faces = np.asarray(hull.faces, dtype=np.int64)
    flat = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
    return fcl.Convex(np.asarray(hull.vertices, dtype=np.float64), len(faces), flat)


def _request() -> fcl.DistanceRequest:
    return fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)


def pair_distance(o1: fcl.CollisionObject, o2: fcl.CollisionObject) -> tuple[float, np.ndarray, np.ndarray]:
    """Signed distance and witness points (world frame), robust at exact contact.

    fcl's EPA returns garbage depths (measured: ~1/6 of random exactly-touching
    box pairs give d ~ -1.4 m) when two shapes touch with zero depth, while its
    contact query reports the true depth. So a negative distance is cross-checked
    with ``fcl.collide``: no collision -> touching (d = 0), a different depth ->
    the contact's (p1 = pos + n depth/2 on o1, p2 = pos - n depth/2 on o2, so
    (p2 - p1)/d = n stays the outward direction from o1 to o2).
    """
    res = fcl.DistanceResult()
    d = float(fcl.distance(o1, o2, _request(), res))
    p1 = np.asarray(res.nearest_points[0], dtype=float)
    p2 = np.asarray(res.nearest_points[1], dtype=float)
    if d >= 0:
        return d, p1, p2
    cres = fcl.CollisionResult()
    fcl.collide(o1, o2, fcl.CollisionRequest(num_max_contacts=8, enable_contact=True), cres)
    if not cres.contacts:
        mid = 0.5 * (p1 + p2)
        return 0.0, mid, mid
    c = max(cres.contacts, key=lambda c: c.penetration_depth)
    depth = float(c.penetration_depth)
    if abs(depth + d) <= 1e-6 * max(1.0, depth):
        return d, p1, p2
    n = np.asarray(c.normal, dtype=float)
    pos = np.asarray(c.pos, dtype=float)
    return -depth, pos + 0.5 * depth * n, pos - 0.5 * depth * n


def scene_penetrations(scene: "Scene", tol: float = 2e-3) -> list[tuple[str, str, float]]:
    """Object pairs of a scene that interpenetrate deeper than ``tol`` at the start.

    Broadphase by fcl's dynamic AABB tree (touching objects pass it), then exact
    signed distance for each candidate pair: an object touching its supporter
    has d ~ 0, which is contact, not penetration.
    """
    names = list(scene.objects)
    geoms = [fcl_geometry(scene.objects[n].shape, scene.objects[n].size) for n in names]
    gid = {id(g): i for i, g in enumerate(geoms)}
    objs = []
    for n, g in zip(names, geoms):
        o = scene.objects[n]
        objs.append(fcl.CollisionObject(g, fcl.Transform(np.asarray(o.rotation, float), np.asarray(o.position, float))))
    mgr = fcl.DynamicAABBTreeCollisionManager()
    mgr.registerObjects(objs)
    mgr.setup()
    out: list[tuple[str, str, float]] = []

    def cb(a: fcl.CollisionObject, b: fcl.CollisionObject, _data: object) -> bool:
        res = fcl.DistanceResult()
        fcl.distance(a, b, fcl.DistanceRequest(), res)  # cheap: only to name the pair
        d, _, _ = pair_distance(a, b)
        if d < -tol:
            i, j = sorted((gid[id(res.o1)], gid[id(res.o2)]))
            out.append((names[i], names[j], -float(d)))
        return False

    mgr.collide(None, cb)
    return sorted(out)
