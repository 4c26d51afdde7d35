"""Collision and signed distance with python-fcl.

Shapes are fcl primitives (Box, Cylinder, Sphere) or ``fcl.Convex`` hulls; an object
is its convex parts (``ObjectSpec.parts``: a bin's floor and walls, a cup's floor
disc and wall segments, a mesh's hull or decomposition): fcl's signed distance is exact only
for primitives and convex shapes (it returns 0 for overlapping general meshes),
so nothing here hands fcl a non-convex BVH.

Two fcl facts shape this module: ``setTranslation`` wants numpy float arrays, and
results name *geometries*, not objects, so every shape gets its own geometry
instance and an explicit ``id(geometry) -> shape index`` map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Mapping, Sequence

import fcl
import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

    from hybrid.world.kinematics import FK, World
    from hybrid.world.scene import Scene, ShapeSpec


def fcl_geometry(shape: str, size: Sequence[float]) -> fcl.CollisionGeometry:
    """A fresh fcl geometry (never shared: results are mapped back by identity)."""
    if shape == "box":
        return fcl.Box(float(size[0]), float(size[1]), float(size[2]))
    if shape in ("cylinder", "cup"):
        return fcl.Cylinder(float(size[0]), float(size[1]))
    if shape == "sphere":
        return fcl.Sphere(float(size[0]))
    raise ValueError(f"unknown shape '{shape}'")


def shape_geometry(sh: "ShapeSpec") -> fcl.CollisionGeometry:
    """A fresh fcl geometry of a frame's shape: primitives by kind, a ``convex`` shape
    (a URDF link's hull, in its bounding box's frame) as ``fcl.Convex``."""
    if sh.shape == "convex":
        faces = np.asarray(sh.faces, dtype=np.int64)
        flat = np.hstack([np.full((len(faces), 1), 3, dtype=np.int64), faces]).ravel()
        return fcl.Convex(np.asarray(sh.vertices, dtype=np.float64), len(faces), flat)
    return fcl_geometry(sh.shape, sh.size)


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
    with ``fcl.collide``: no collision -> touching (d = 0), a contact depth less
    than half of EPA's -> EPA failed, use the contact's (p1 = pos + n depth/2 on o1, p2 = pos - n depth/2 on o2, so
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
    if depth >= 0.5 * -d - 1e-6:
        # plausible: keep EPA's (smooth in q; the contact depths of curved shapes
        # are noisier, ~1e-4 m)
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
    geoms, owner, objs = [], [], []
    for i, n in enumerate(names):  # one fcl object per convex part, mapped back to its object
        o = scene.objects[n]
        R, p = np.asarray(o.rotation, float), np.asarray(o.position, float)
        for part in o.parts():
            g = shape_geometry(part)
            geoms.append(g)
            owner.append(i)
            objs.append(fcl.CollisionObject(g, fcl.Transform(R @ part.origin.R, p + R @ part.origin.t)))
    gid = {id(g): k for k, g in enumerate(geoms)}
    mgr = fcl.DynamicAABBTreeCollisionManager()
    mgr.registerObjects(objs)
    mgr.setup()

    def cb(a: fcl.CollisionObject, b: fcl.CollisionObject, _data: object) -> bool:
        res = fcl.DistanceResult()
        fcl.distance(a, b, fcl.DistanceRequest(), res)  # cheap: only to name the pair
        i, j = sorted((owner[gid[id(res.o1)]], owner[gid[id(res.o2)]]))
        if i == j:  # parts of one object
            return False
        d, _, _ = pair_distance(a, b)
        if d < -tol:
            deepest[(names[i], names[j])] = max(deepest.get((names[i], names[j]), 0.0), -float(d))
        return False

    deepest: dict[tuple[str, str], float] = {}
    mgr.collide(None, cb)
    return sorted((a, b, d) for (a, b), d in deepest.items())


# ----------------------------------------------------------------------------- world model


@dataclass
class DistanceResult:
    """Signed distances of shape pairs in one configuration.

    ``pairs[k] = (frame1, frame2)``; ``shapes[k]`` the shape indices in the model;
    ``d[k]`` the signed distance (negative = penetration depth); ``p1[k]`` on
    shape 1 and ``p2[k]`` on shape 2 the world witness points; ``normal[k]`` the
    unit direction from shape 1 to shape 2, (p2 - p1) / d when |d| is not tiny
    (the gradient direction of d w.r.t. moving shape 2).
    """

    pairs: list[tuple[str, str]]
    shapes: np.ndarray  # (P, 2) int
    d: np.ndarray  # (P,)
    p1: np.ndarray  # (P, 3)
    p2: np.ndarray  # (P, 3)
    normal: np.ndarray  # (P, 3)

    def __len__(self) -> int:
        return len(self.pairs)


def _rigid_groups(world: "World") -> tuple[np.ndarray, np.ndarray]:
    """group[f]: the frame that owns f's rigid body (fixed joints merge with the
    parent); parent_group[g]: the group g hangs from (-1 for roots)."""
    F = len(world.frames)
    group = np.arange(F)
    for i, f in enumerate(world.frames):
        p = world.parent_idx[i]
        if f.joint == "fixed" and p >= 0:
            group[i] = group[p]
    parent_group = np.full(F, -1)
    for i in range(F):
        p = world.parent_idx[i]
        if group[i] == i and p >= 0:
            parent_group[i] = group[p]
    return group, parent_group


class CollisionModel:
    """fcl objects for every shape of a :class:`World`, a broadphase, pair filters.

    Pairs skipped by default (contact by construction, not collision):
    shapes of one rigid body; bodies joined by one joint (adjacent robot links,
    an object and the supporter it is attached to, the held object and the
    gripper through the manipulation frame); pairs named in ``supports``
    (object -> its supporters, e.g. ``KinematicStructure.supports``: a board on
    two posts touches both); ``held`` against the gripper's rigid body; extra
    ``exclude`` pairs; and, unless ``include_static``, pairs of two shapes no
    joint moves (their distance is a constant of the scene).
    """

    def __init__(
        self,
        world: "World",
        supports: Mapping[str, Sequence[str]] | None = None,
        held: str | None = None,
        exclude: Iterable[tuple[str, str]] = (),
        include_static: bool = False,
    ) -> None:
        self.world = world
        owner, specs = [], []
        for i, f in enumerate(world.frames):
            for sh in f.shapes:
                owner.append(i)
                specs.append(sh)
        self.owner = np.array(owner, dtype=int)  # shape -> frame index
        self.specs = specs
        self.geoms = [shape_geometry(sh) for sh in specs]
        self._gid = {id(g): k for k, g in enumerate(self.geoms)}
        self.objects = [fcl.CollisionObject(g, fcl.Transform()) for g in self.geoms]
        self.local_R = np.array([sh.origin.R for sh in specs]).reshape(-1, 3, 3)
        self.local_t = np.array([sh.origin.t for sh in specs]).reshape(-1, 3)
        static_frame: np.ndarray = ~np.asarray(world.ancestor_mask.any(axis=1))
        self.moving_shapes = np.flatnonzero(~static_frame[self.owner]) if len(owner) else np.zeros(0, int)
        self._allowed = self._pair_filter(supports or {}, held, exclude, include_static, static_frame)
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._manager.registerObjects(self.objects)
        self._placed = False

    @property
    def names(self) -> list[str]:
        """Frame name of each shape."""
        return [self.world.frames[i].name for i in self.owner]

    def _pair_filter(self, supports, held, exclude, include_static, static_frame) -> np.ndarray:
        S = len(self.specs)
        group, parent_group = _rigid_groups(self.world)
        g = group[self.owner]
        pg = parent_group[g]
        allowed = np.ones((S, S), dtype=bool)
        np.fill_diagonal(allowed, False)
        allowed &= g[:, None] != g[None, :]
        allowed &= pg[:, None] != g[None, :]
        allowed &= g[:, None] != pg[None, :]
        if not include_static:
            st = static_frame[self.owner]
            allowed &= ~(st[:, None] & st[None, :])
        idx = self.world.index
        by_frame: dict[int, list[int]] = {}
        for k, f in enumerate(self.owner):
            by_frame.setdefault(int(f), []).append(k)
        bad = [(x, y) for x, ys in supports.items() for y in ys] + list(exclude)
        bad += [tuple(p) for p in getattr(self.world, "disabled", ()) if len(p) == 2]
        if held is not None and self.world.gripper is not None:
            grip_group = group[idx[self.world.gripper]]
            bad += [(held, self.world.frames[j].name) for j in np.flatnonzero(group == grip_group)]
        for a, b in bad:
            if a in idx and b in idx:
                for i in by_frame.get(idx[a], []):
                    for j in by_frame.get(idx[b], []):
                        allowed[i, j] = allowed[j, i] = False
        return allowed

    def allowed_pairs(self) -> np.ndarray:
        """(P, 2) shape index pairs (i < j) that the filters let through."""
        i, j = np.nonzero(np.triu(self._allowed, 1))
        return np.stack([i, j], axis=1)

    def update(self, fk: "FK", t: int = 0) -> None:
        """Move the fcl objects to configuration t of ``fk`` (moving shapes only,
        after the first call)."""
        sel = self.moving_shapes if self._placed else np.arange(len(self.specs))
        if len(sel) == 0:
            self._placed = True
            return
        Rf = fk.rot[t, self.owner[sel]]
        R = Rf @ self.local_R[sel]
        p = fk.pos[t, self.owner[sel]] + np.einsum("sij,sj->si", Rf, self.local_t[sel])
        for k, Rk, pk in zip(sel, R, p):
            self.objects[k].setTransform(fcl.Transform(Rk, pk))
        if self._placed:
            self._manager.update()
        else:
            self._manager.setup()
            self._placed = True

    def _candidates(self, margin: float) -> list[tuple[int, int, float, np.ndarray, np.ndarray]]:
        """Broadphase: the AABB tree calls us for every pair whose boxes are within
        the pruning distance we hand back; returning ``margin`` (never the running
        minimum) makes it enumerate all pairs closer than margin, not just the
        closest one."""
        out = []
        allowed, gid = self._allowed, self._gid
        req = fcl.DistanceRequest()

        def cb(o1: fcl.CollisionObject, o2: fcl.CollisionObject, _data: object) -> tuple[bool, float]:
            r = fcl.DistanceResult()
            fcl.distance(o1, o2, req, r)  # names the pair; cheap without witness points
            i, j = gid[id(r.o1)], gid[id(r.o2)]
            if allowed[i, j] and r.min_distance < margin:
                if i > j:
                    i, j, o1, o2 = j, i, o2, o1
                d, p1, p2 = pair_distance(o1, o2)
                out.append((i, j, d, p1, p2))
            return False, margin

        self._manager.distance(None, cb)
        return out

    def signed_distances(
        self,
        fk: "FK",
        t: int = 0,
        pairs: Iterable[tuple[str, str]] | None = None,
        margin: float = 0.1,
    ) -> DistanceResult:
        """Signed distances with witness points at configuration ``t`` of ``fk``.

        Without ``pairs``: every allowed shape pair closer than ``margin`` (found by
        the broadphase). With ``pairs`` (frame names): exactly those pairs, all
        shapes of each frame, whatever their distance and the filters.
        """
        self.update(fk, t)
        rows: list[tuple[int, int, float, np.ndarray, np.ndarray]] = []
        if pairs is None:
            rows = sorted(self._candidates(margin), key=lambda r: (r[0], r[1]))
        else:
            by_frame: dict[str, list[int]] = {}
            for k, name in enumerate(self.names):
                by_frame.setdefault(name, []).append(k)
            for a, b in pairs:
                for i in by_frame.get(a, []):
                    for j in by_frame.get(b, []):
                        d, p1, p2 = pair_distance(self.objects[i], self.objects[j])
                        rows.append((i, j, d, p1, p2))
        return self._result(rows)

    def _result(self, rows) -> DistanceResult:
        names = self.names
        P = len(rows)
        shapes = np.array([(r[0], r[1]) for r in rows], dtype=int).reshape(P, 2)
        d = np.array([r[2] for r in rows], dtype=float)
        p1 = np.array([r[3] for r in rows], dtype=float).reshape(P, 3)
        p2 = np.array([r[4] for r in rows], dtype=float).reshape(P, 3)
        normal = np.zeros((P, 3))
        for k in range(P):
            normal[k] = self._normal(shapes[k, 0], shapes[k, 1], d[k], p1[k], p2[k])
        return DistanceResult([(names[i], names[j]) for i, j in shapes], shapes, d, p1, p2, normal)

    def _normal(self, i: int, j: int, d: float, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """(p2 - p1)/d, or at (near) exact contact the contact normal (fcl's points
        coincide there), or as a last resort the centre-to-centre direction."""
        v = p2 - p1
        if abs(d) > 1e-9 and np.linalg.norm(v) > 1e-9:
            return v / d
        res = fcl.CollisionResult()
        fcl.collide(self.objects[i], self.objects[j], fcl.CollisionRequest(num_max_contacts=1, enable_contact=True), res)
        if res.contacts:
            n = np.asarray(res.contacts[0].normal, dtype=float)
            if res.contacts[0].o1 is not self.geoms[i]:
                n = -n
            return n / np.linalg.norm(n)
        c = self.objects[j].getTranslation() - self.objects[i].getTranslation()
        nc = np.linalg.norm(c)
        return c / nc if nc > 0 else np.array([0.0, 0.0, 1.0])

    def distance_jacobian(self, fk: "FK", res: DistanceResult, t: int = 0) -> np.ndarray:
        """Gradient (P, n) of each signed distance w.r.t. q at configuration t:
        d' = n . (J_p2 - J_p1), J_p the Jacobian of the witness point as a material
        point of its shape's frame (exact where the witness points move smoothly)."""
        if len(res) == 0:
            return np.zeros((0, self.world.n))
        f1, f2 = self.owner[res.shapes[:, 0]], self.owner[res.shapes[:, 1]]
        J1 = _point_jac(fk, t, f1, res.p1)
        J2 = _point_jac(fk, t, f2, res.p2)
        return np.einsum("pi,pin->pn", res.normal, J2 - J1)


def _point_jac(fk: "FK", t: int, frames: np.ndarray, p: np.ndarray) -> np.ndarray:
    world = fk.world
    rows = fk.rows[frames]
    P, n = len(frames), world.n
    Jp = np.zeros((P, 3, n))
    Ja = np.zeros((P, 3, n))
    m = rows >= 0
    if m.any() and fk.has_jacobians:
        assert fk._Jp is not None and fk._Ja is not None
        Jp[m] = fk._Jp[t, rows[m]]
        Ja[m] = fk._Ja[t, rows[m]]
    off = p - fk.pos[t, frames]
    from hybrid.world.rotations import skew

    return Jp - skew(off) @ Ja


def signed_distances(
    world_or_model: "World | CollisionModel",
    q: np.ndarray,
    pairs: Iterable[tuple[str, str]] | None = None,
    margin: float = 0.1,
    jacobian: bool = False,
) -> tuple[list[tuple[str, str]], np.ndarray, np.ndarray, np.ndarray] | tuple:
    """One-call form: ``(pairs, d, p1, p2)`` (and the (P, n) gradient if
    ``jacobian``) for configuration q. Reuse a :class:`CollisionModel` across calls
    (building one costs fcl object creation)."""
    model = world_or_model if isinstance(world_or_model, CollisionModel) else CollisionModel(world_or_model)
    fk = model.world.fk(np.asarray(q, dtype=float)[None] if np.ndim(q) == 1 else q, jacobians=jacobian)
    res = model.signed_distances(fk, 0, pairs, margin)
    if jacobian:
        return res.pairs, res.d, res.p1, res.p2, model.distance_jacobian(fk, res)
    return res.pairs, res.d, res.p1, res.p2


def distance_jacobian(model: CollisionModel, fk: "FK", res: DistanceResult, t: int = 0) -> np.ndarray:
    """Module-level form of :meth:`CollisionModel.distance_jacobian`."""
    return model.distance_jacobian(fk, res, t)
