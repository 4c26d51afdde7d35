"""Collision avoidance across kinematic switches: a fixed number of INEQ slots per slice.

Feature value at slice t: the ``dim`` largest values of (margin - d) over all
relevant pairs, sorted (d the signed distance), used as INEQ rows (<= 0).
Why slots and not rai's accumulated sum of max(0, margin - d): the hinge inside
the sum makes the augmented Lagrangian non-smooth exactly at the constraint
boundary and Gauss-Newton then crawls (measured: ~4 evaluations per step),
while an order statistic of smooth distances is continuous and each slot is a
smooth INEQ row almost everywhere (the AL squares the max(0, .) itself). A fixed
slot count keeps the Jacobian pattern fixed (the slice's n columns), so the
banded pattern analysis is done once; more close pairs than slots in one slice
are counted in ``stats['overflow']``. The gradient of a pair is n^T J_p1 from
the witness point p1 on the moving shape, n = (p2 - p1)/|p2 - p1|.

Which shapes are where at slice t follows the manipulation schedule (paper
section 4.2): the held object rides on the manipulation frame; every other
object sits at its last placement (a constant). Pairs: robot links x objects
(except the held one, which is in the hand) and held object x other objects.
Between the held object and its pick and place supporters the margin is
``contact_margin`` (-0.5 mm): touching there is the intended contact, deeper
penetration is not; the slack keeps the penalty's kink away from the exact
contact that the place equality enforces. The same holds between the robot and
the object it is about to grasp (the slice before) or has just released (the
slice after), marked in ``Schedule.touch``.

Robot links are also kept clear of the object the gripper holds (kind 2) and of
each other (kind 3, pairs of non-adjacent links: neither frame is the nearest
shaped ancestor of the other), since a link through the held object or through
another link is as unexecutable as one through the tower. Only the links of the
``contact_frames`` (the robot file's declared grasp contact, by default the
gripper frame) may touch the held object, and the object about to be grasped or
just released; both shapes of those pairs move, so their gradient has both
frames' Jacobians.

Cost: pairs are culled by a bounding-sphere test and then by a separating-axis
lower bound on oriented boxes (exact lower bounds of the distance, so a culled
pair truly contributes 0); only separated survivors go to fcl (~18 us per query
from Python). Touching or overlapping pairs (face-axis gap <= ``contact_tol``)
never reach fcl: its EPA aborts the whole process on exactly touching boxes
and is erratic near contact; there the largest face-axis gap (an upper bound of
the penetration depth for boxes; cylinders use their bounding box) and its
analytic gradient are used instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from hybrid.komo.kin import MANIP, Chain, KinState, cross
from hybrid.world.collision import fcl_geometry, pair_distance, shape_geometry


@dataclass
class Body:
    """A scene object for KOMO: shape, size (box full sizes, cylinder (r, h), sphere
    (r,), convex: its bounding box's full sizes with ``vertices``/``faces`` in that
    box's frame), pose. ``part_of`` names the scene object a wall of a container
    belongs to (its floor is the body named like the object): such parts are fixed
    bodies of their own, and not objects of the report."""

    name: str
    shape: str
    size: tuple[float, ...]
    R: np.ndarray
    p: np.ndarray
    fixed: bool = False
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    part_of: str = ""
    # (R, p) of the scene object when this body (a container's floor) is not at its pose
    object_pose: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def half(self) -> np.ndarray:
        if self.shape in ("box", "convex"):  # a convex hull's origin is its bounding box
            return np.asarray(self.size, float) / 2
        if self.shape == "sphere":
            return np.full(3, float(self.size[0]))
        r, h = self.size
        return np.array([r, r, h / 2])

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.half))

    def geometry(self) -> fcl.CollisionGeometry:
        if self.shape == "convex":
            from hybrid.world.scene import ShapeSpec

            return shape_geometry(ShapeSpec("convex", self.size, vertices=self.vertices, faces=self.faces))
        return fcl_geometry(self.shape, self.size)


def object_bodies(o) -> list[Body]:  # type: ignore[no-untyped-def]
    """The KOMO bodies of a scene object (:class:`hybrid.world.scene.ObjectSpec`).

    A single convex part is one body at the object's pose. Several parts (a bin's
    floor and walls, a cup's floor disc and wall segments, a mesh's decomposition) are
    one body per part when the object is fixed, the first (the floor) named like the
    object; a movable one is one body (KOMO moves one body per object), its bounding
    box or a cup's closed cylinder, conservative: nothing goes inside it while it can
    move."""
    R, p = np.asarray(o.rotation, float), np.asarray(o.position, float)
    parts = o.parts()
    if len(parts) > 1 and not o.fixed:
        closed = ("cylinder", tuple(float(v) for v in o.size)) if o.shape == "cup" else \
            ("box", tuple(float(v) for v in o.extents))
        parts = (type(parts[0])(*closed),)
    out = []
    for k, sh in enumerate(parts):
        Rk, pk = R @ sh.origin.R, p + R @ sh.origin.t
        moved = k == 0 and (np.abs(sh.origin.t).max() > 0 or np.abs(sh.origin.R - np.eye(3)).max() > 0)
        out.append(Body(o.name if k == 0 else f"{o.name}/part{k}", sh.shape, tuple(sh.size), Rk, pk,
                        fixed=o.fixed, vertices=sh.vertices, faces=sh.faces, part_of="" if k == 0 else o.name,
                        object_pose=(R, p) if moved else None))
    return out


@dataclass
class Schedule:
    """Who is held when, and where every object rests, for slices -k..T-1 (row t + k)."""

    holder: np.ndarray  # (Tk,) object index held at the slice, -1 = none
    R: np.ndarray  # (Tk, O, 3, 3) pose of each object when not held (last placement)
    p: np.ndarray  # (Tk, O, 3)
    contact: np.ndarray  # (Tk, O) bool: margin 0 between the held object and this one
    k: int
    # (Tk, O) bool: the robot may touch this object at this slice (the slice before a grasp
    # and after a release: the gripper is at the object though it is not held there)
    touch: np.ndarray | None = None
    # (Tk, O): for contact pairs, a margin below ``Collisions.contact_margin`` where the end
    # configuration itself comes closer by the feature's estimate (a cylinder beside a box
    # is collided as its bounding box when touching); None: the contact margin everywhere
    contact_floor: np.ndarray | None = None

    def contact_margins(self, rows: np.ndarray, o: np.ndarray, contact_margin: float) -> np.ndarray:
        if self.contact_floor is None:
            return np.full(np.shape(o), contact_margin)
        return np.minimum(contact_margin, self.contact_floor[rows, o])


def _sat_lower_bound(R1, c1, h1, R2, c2, h2) -> np.ndarray:
    """Lower bound of the distance between oriented boxes (M,...) from the 6 face axes."""
    D = c2 - c1
    C = np.swapaxes(R1, -1, -2) @ R2  # (M, 3, 3)
    aC = np.abs(C)
    g1 = np.abs(np.einsum("mji,mj->mi", R1, D)) - h1 - np.einsum("mji,mi->mj", aC, h2)
    g2 = np.abs(np.einsum("mji,mj->mi", R2, D)) - h2 - np.einsum("mij,mi->mj", aC, h1)
    return np.maximum(g1.max(axis=1), g2.max(axis=1))


def _sat_gap_grad(R1, c1, h1, R2, c2, h2):
    """Largest face-axis gap (the signed-distance estimate used for touching or
    overlapping pairs, an upper bound of the penetration depth) and its gradient
    with respect to box 1's angular velocity and centre velocity (box 2 is static).

    Why not fcl here: its EPA aborts the process on exactly touching faces
    (``validateNearestFeatureOfPolytopeBeingEdge``) and returns erratic depths
    near contact, while this estimate is exact for separation along a face axis
    and smooth between axis switches.
    """
    M = R1.shape[0]
    D = c2 - c1
    C = np.swapaxes(R1, -1, -2) @ R2
    aC = np.abs(C)
    pd1 = np.einsum("mji,mj->mi", R1, D)
    pd2 = np.einsum("mji,mj->mi", R2, D)
    g1 = np.abs(pd1) - h1 - np.einsum("mji,mi->mj", aC, h2)
    g2 = np.abs(pd2) - h2 - np.einsum("mij,mi->mj", aC, h1)
    G = np.concatenate([g1, g2], axis=1)  # (M, 6)
    a = G.argmax(axis=1)
    m = np.arange(M)
    gap = G[m, a]
    gw = np.zeros((M, 3))
    gc = np.zeros((M, 3))
    one = a < 3
    if one.any():  # axis u = column j of R1 (rotates with box 1)
        mm, j = m[one], a[one]
        u = R1[mm, :, j]
        sgn = np.sign(pd1[mm, j])[:, None]
        sig = np.sign(C[mm, j, :])  # (M1, 3): sign(u . a2_i)
        A2 = R2[mm]  # columns a2_i
        cr = cross(u[:, None, :], np.swapaxes(A2, 1, 2))  # u x a2_i, (M1, 3, 3)
        gw[mm] = sgn * cross(u, D[mm]) - np.einsum("mi,mi,mic->mc", h2[mm], sig, cr)
        gc[mm] = -sgn * u
    two = ~one
    if two.any():  # axis u = column j of R2 (static)
        mm, j = m[two], a[two] - 3
        u = R2[mm, :, j]
        sgn = np.sign(pd2[mm, j])[:, None]
        sig = np.sign(C[mm, :, j])  # sign(a1_i . u)
        A1 = np.swapaxes(R1[mm], 1, 2)  # rows a1_i
        cr = cross(A1, u[:, None, :])  # a1_i x u
        gw[mm] = -np.einsum("mi,mi,mic->mc", h1[mm], sig, cr)
        gc[mm] = -sgn * u
    return gap, gw, gc


@dataclass
class Collisions:
    """Per slice, the ``dim`` largest values of (margin - d) over all relevant pairs: use as INEQ."""

    chain: Chain
    bodies: list[Body]
    schedule: Schedule
    margin: float = 0.02
    dim: int = 4  # slots per slice
    contact_tol: float = 1e-4  # SAT gap below this: treated as touching/overlapping (no fcl)
    contact_margin: float = -5e-4  # for supporter pairs: up to 0.5 mm of overlap is contact, not collision
    stats: dict = field(default_factory=lambda: {"candidates": 0, "fcl": 0})
    broadphase_slack: float = 0.05  # m of extra reach of the reused broadphase (0: recompute always)
    self_margin: float = 0.01  # m between non-adjacent links
    # m between the grasp links (the hand that comes straight down onto an object) and
    # other objects: posts packed side by side leave the hand less than the margin
    grasp_margin: float = 0.005
    # frames whose shapes make the grasp (may touch the held object); None: the chain's
    contact_frames: tuple[str, ...] | None = None
    _cache: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.columns = np.arange(self.chain.n)
        self.fm = self.chain.index[MANIP]
        links = []
        for fname, shapes in self.chain.shapes.items():
            for s in shapes:
                links.append((self.chain.index[fname], s))
        self.link_frame = np.array([f for f, _ in links], dtype=np.int64)
        self.link_R = np.array([s.origin.R for _, s in links]).reshape(-1, 3, 3)
        self.link_t = np.array([s.origin.t for _, s in links]).reshape(-1, 3)
        self.link_half = np.array([Body("", s.shape, s.size, np.eye(3), np.zeros(3)).half for _, s in links]).reshape(-1, 3)
        self.link_obj = [fcl.CollisionObject(shape_geometry(s), fcl.Transform()) for _, s in links]
        self.obj_half = np.array([b.half for b in self.bodies]).reshape(-1, 3)
        self.obj_obj = [fcl.CollisionObject(b.geometry(), fcl.Transform()) for b in self.bodies]
        self._rL = np.linalg.norm(self.link_half, axis=1)
        self._rO = np.linalg.norm(self.obj_half, axis=1)
        cf = self.contact_frames if self.contact_frames is not None else getattr(
            self.chain, "contact_frames", (self.chain.gripper,))
        cfi = {self.chain.index[f] for f in cf if f in self.chain.index}
        self.link_grasp = np.array([f in cfi for f in self.link_frame], bool)
        # non-adjacent link pairs (adjacent: one frame is the nearest shaped ancestor of the other)
        shaped = sorted({int(f) for f in self.link_frame})
        parent = {i: j.parent for i, j in enumerate(self.chain.joints)}
        near_anc = {}
        for f in shaped:
            a = parent[f]
            while a >= 0 and a not in shaped:
                a = parent[a]
            near_anc[f] = a
        disabled: frozenset[frozenset[str]] = getattr(self.chain, "disabled_pairs", frozenset())
        pa, pb = [], []
        for a in range(len(links)):
            for b in range(a + 1, len(links)):
                fa, fb = int(self.link_frame[a]), int(self.link_frame[b])
                if fa == fb or near_anc[fa] == fb or near_anc[fb] == fa:
                    continue
                if frozenset((self.chain.names[fa], self.chain.names[fb])) in disabled:
                    continue
                pa.append(a)
                pb.append(b)
        self.self_pairs = (np.array(pa, np.int64), np.array(pb, np.int64))

    # -- geometry at a batch of slices ------------------------------------------------
    def poses(self, X: np.ndarray, t: np.ndarray, K: KinState | None = None):
        K = self.chain.fk(X) if K is None else K
        S = self.schedule
        rows = t + S.k
        Rf, pf = K.R[:, self.link_frame], K.p[:, self.link_frame]
        RL = Rf @ self.link_R
        cL = pf + np.einsum("blij,lj->bli", Rf, self.link_t)
        RO, cO = S.R[rows], S.p[rows]  # fancy indexing copies already
        h = S.holder[rows]
        hb = np.flatnonzero(h >= 0)
        RO[hb, h[hb]] = K.R[hb, self.fm]
        cO[hb, h[hb]] = K.p[hb, self.fm]
        return K, RL, cL, RO, cO, h, rows

    def _sphere_candidates(self, cL, cO, h, rows, extra: float):
        """Pairs whose bounding spheres are closer than their reach + ``extra``:
        (b, i, o) link i vs object o, and (j, o) held object at slice hb[j] vs o."""
        S = self.schedule
        O = cO.shape[1]
        rL, rO = self._rL, self._rO
        reach = self.margin + extra
        # links x objects (not the held one): first one sphere around all links per slice
        cR = cL.mean(axis=1)
        dR = cL - cR[:, None]
        rR = np.sqrt(np.einsum("blc,blc->bl", dR, dR).max(axis=1)) + rL.max()
        dv = cO - cR[:, None]
        ok = np.einsum("boc,boc->bo", dv, dv) < (rR[:, None] + rO[None, :] + reach) ** 2
        ok &= np.arange(O)[None, :] != h[:, None]
        bb, oo = np.nonzero(ok)
        link = np.zeros((3, 0), np.int64)
        if bb.size:
            dv = cL[bb] - cO[bb, oo][:, None, :]  # (P, L, 3)
            near = np.einsum("plc,plc->pl", dv, dv) < (rL[None, :] + rO[oo][:, None] + reach) ** 2
            p, i = np.nonzero(near)
            link = np.stack([bb[p], i, oo[p]])
        hb = np.flatnonzero(h >= 0)
        held = np.zeros((2, 0), np.int64)
        if hb.size:
            hh = h[hb]
            dv = cO[hb, hh][:, None] - cO[hb]
            mar = np.where(S.contact[rows[hb]], S.contact_margins(rows[hb][:, None], np.arange(O)[None, :],
                                                                   self.contact_margin), self.margin)
            lim = np.maximum(rO[hh][:, None] + rO[None, :] + mar + extra, 0.0)
            ok = (np.einsum("boc,boc->bo", dv, dv) < lim**2) & (np.arange(O)[None, :] != hh[:, None])
            held = np.stack(np.nonzero(ok))
        return link, held

    def _cached_candidates(self, cL, cO, h, rows):
        """:meth:`_sphere_candidates` at margin_extra 0 or a superset of it, reused
        across evaluations: built with ``broadphase_slack`` of extra reach, it stays a
        superset while every shape centre has moved less than half the slack (a
        sphere distance shrinks by at most the two centres' displacements)."""
        c = self._cache
        if (c is not None and c[0].shape == cL.shape and c[1].shape == cO.shape
                and np.array_equal(c[2], rows)):
            dl = cL - c[0]
            do = cO - c[1]
            mv = np.sqrt(max(np.einsum("blc,blc->bl", dl, dl).max(initial=0.0),
                             np.einsum("boc,boc->bo", do, do).max(initial=0.0)))
            if 2.0 * mv < self.broadphase_slack:
                return c[3], c[4]
        link, held = self._sphere_candidates(cL, cO, h, rows, self.broadphase_slack)
        self._cache = (cL.copy(), cO.copy(), rows.copy(), link, held)
        return link, held

    def pairs(self, RL, cL, RO, cO, h, rows, margin_extra: float = 0.0, cached: bool = False,
              gaps: bool = False):
        """Candidate pairs (b, kind, i, o, margin): kind 0 = link i vs object o, 1 = held vs o.

        The same set with ``cached`` (a reused broadphase superset, filtered by the exact
        sphere test here) as without: the feature stays a function of x alone. With
        ``gaps`` also each pair's largest face-axis gap (the SAT bound used to cull)."""
        S = self.schedule
        rL, rO = self._rL, self._rO
        reach = self.margin + margin_extra
        if cached and margin_extra == 0.0 and self.broadphase_slack > 0:
            link, held = self._cached_candidates(cL, cO, h, rows)
            b, i, o = link
            if b.size:  # the exact per-link sphere test of the uncached path
                dv = cL[b, i] - cO[b, o]
                ok = np.einsum("pc,pc->p", dv, dv) < (rL[i] + rO[o] + reach) ** 2
                b, i, o = b[ok], i[ok], o[ok]
        else:
            link, held = self._sphere_candidates(cL, cO, h, rows, margin_extra)
            b, i, o = link
        out = []
        if b.size:
            lb = _sat_lower_bound(RL[b, i], cL[b, i], self.link_half[i], RO[b, o], cO[b, o], self.obj_half[o])
            keep = lb < reach
            b, i, o = b[keep], i[keep], o[keep]
            lm = np.where(self.link_grasp[i], min(self.grasp_margin, self.margin), self.margin)
            if S.touch is not None:
                lm[S.touch[rows[b], o] & self.link_grasp[i]] = self.contact_margin
            out.append((b, np.zeros_like(b), i, o, lm, lb[keep]))
        # held object x other objects
        hb = np.flatnonzero(h >= 0)
        j, o = held
        if j.size:
            hh = h[hb]
            bb, hj = hb[j], hh[j]
            mj = np.where(S.contact[rows[bb], o], S.contact_margins(rows[bb], o, self.contact_margin), self.margin)
            if cached and margin_extra == 0.0 and self.broadphase_slack > 0:
                dv = cO[bb, hj] - cO[bb, o]
                lim = np.maximum(rO[hj] + rO[o] + mj, 0.0)
                ok = np.einsum("pc,pc->p", dv, dv) < lim**2
                bb, hj, o, mj = bb[ok], hj[ok], o[ok], mj[ok]
            lb = _sat_lower_bound(RO[bb, hj], cO[bb, hj], self.obj_half[hj], RO[bb, o], cO[bb, o], self.obj_half[o])
            keep = lb < mj + margin_extra
            out.append((bb[keep], np.ones(int(keep.sum()), np.int64), hj[keep], o[keep], mj[keep], lb[keep]))
        # robot links x the held object (not the grasp links), and non-adjacent link pairs
        if hb.size:
            hh = h[hb]
            dv = cL[hb] - cO[hb, hh][:, None, :]
            lim = rL[None, :] + rO[hh][:, None] + self.margin + margin_extra
            ok = (np.einsum("blc,blc->bl", dv, dv) < lim**2) & ~self.link_grasp[None, :]
            j2, i2 = np.nonzero(ok)
            if j2.size:
                bb, oo = hb[j2], hh[j2]
                lb = _sat_lower_bound(RL[bb, i2], cL[bb, i2], self.link_half[i2], RO[bb, oo], cO[bb, oo],
                                      self.obj_half[oo])
                keep = lb < self.margin + margin_extra
                out.append((bb[keep], np.full(int(keep.sum()), 2, np.int64), i2[keep], oo[keep],
                            np.full(int(keep.sum()), self.margin), lb[keep]))
        la, lc = self.self_pairs
        if la.size:
            dv = cL[:, la] - cL[:, lc]
            lim = rL[la] + rL[lc] + self.self_margin + margin_extra
            bb, pp = np.nonzero(np.einsum("bpc,bpc->bp", dv, dv) < lim[None] ** 2)
            if bb.size:
                ia, ic = la[pp], lc[pp]
                lb = _sat_lower_bound(RL[bb, ia], cL[bb, ia], self.link_half[ia], RL[bb, ic], cL[bb, ic],
                                      self.link_half[ic])
                keep = lb < self.self_margin + margin_extra
                out.append((bb[keep], np.full(int(keep.sum()), 3, np.int64), ia[keep], ic[keep],
                            np.full(int(keep.sum()), self.self_margin), lb[keep]))
        if not out:
            e = np.zeros(0, np.int64)
            res = (e, e, e, e, np.zeros(0), np.zeros(0))
        else:
            res = tuple(np.concatenate(c) for c in zip(*out))  # type: ignore[assignment]
        return res if gaps else res[:5]

    def distance(self, kind, i, o, RL, cL, RO, cO, b):
        """fcl signed distance and witness points of one candidate pair."""
        if kind in (0, 2, 3):
            o1 = self.link_obj[i]
            o1.setTransform(fcl.Transform(RL[b, i], cL[b, i]))
        else:
            o1 = self.obj_obj[i]
            o1.setTransform(fcl.Transform(RO[b, i], cO[b, i]))
        if kind == 3:
            o2 = self.link_obj[o]
            o2.setTransform(fcl.Transform(RL[b, o], cL[b, o]))
        else:
            o2 = self.obj_obj[o]
            o2.setTransform(fcl.Transform(RO[b, o], cO[b, o]))
        return pair_distance(o1, o2)

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.evaluate_fk(self.chain.fk(X), X, t)

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        K, RL, cL, RO, cO, h, rows = self.poses(X, t, K)
        B, n, S = X.shape[0], self.chain.n, self.dim
        y = np.full((B, S), -self.margin)  # an empty slot reads as a pair 2 margins away
        J = np.zeros((B, S, n))
        b, kind, i, o, mar, gap = self.pairs(RL, cL, RO, cO, h, rows, cached=True, gaps=True)
        self.stats["candidates"] += int(b.size)
        if b.size == 0:
            return y, J
        M = b.size
        R1, c1, h1 = self._shape1(kind, i, b, RL, cL, RO, cO)
        R2, c2, h2 = self._shape2(kind, o, b, RL, cL, RO, cO)
        link1 = kind != 1
        frame1 = np.where(link1, self.link_frame[np.where(link1, i, 0)], self.fm)
        # the second shape moves for kinds 2 (the held object) and 3 (a link)
        frame2 = np.where(kind == 2, self.fm, np.where(kind == 3, self.link_frame[np.where(kind == 3, o, 0)], -1))
        val = np.empty(M)
        G = np.empty((M, n))
        near = np.flatnonzero(gap <= self.contact_tol)  # touching or overlapping: SAT estimate
        if near.size:  # d(margin - gap)/dx = -(gw^T J_ang + gc^T J_pos(c1)) (+ the same for shape 2)
            bn = b[near]
            _, gw, gc = _sat_gap_grad(R1[near], c1[near], h1[near], R2[near], c2[near], h2[near])
            Jp = self._point_jac(K, bn, frame1[near], c1[near])
            Jw = self._ang_jac(K, bn, frame1[near])
            val[near] = mar[near] - gap[near]
            G[near] = -np.einsum("mc,mcn->mn", gw, Jw) - np.einsum("mc,mcn->mn", gc, Jp)
            mv = np.flatnonzero(frame2[near] >= 0)
            if mv.size:  # a rigid motion of both shapes keeps the gap: g2c = -gc, g2w = -gw - (c1 - c2) x gc
                m2 = near[mv]
                g2c = -gc[mv]
                g2w = -gw[mv] - cross(c1[m2] - c2[m2], gc[mv])
                Jp2 = self._point_jac(K, b[m2], frame2[m2], c2[m2])
                Jw2 = self._ang_jac(K, b[m2], frame2[m2])
                G[m2] -= np.einsum("mc,mcn->mn", g2w, Jw2) + np.einsum("mc,mcn->mn", g2c, Jp2)
        far = np.flatnonzero(gap > self.contact_tol)  # separated: fcl distance (GJK, no EPA)
        if far.size:
            P1 = np.empty((far.size, 3))
            P2 = np.empty((far.size, 3))
            N = np.empty((far.size, 3))
            for q, m in enumerate(far):
                d, p1, p2 = self.distance(int(kind[m]), int(i[m]), int(o[m]), RL, cL, RO, cO, int(b[m]))
                val[m] = mar[m] - d
                P1[q] = p1
                P2[q] = p2
                dv = p2 - p1
                nd = np.linalg.norm(dv)
                N[q] = dv / nd if nd > 1e-12 else (c2[m] - c1[m]) / max(np.linalg.norm(c2[m] - c1[m]), 1e-12)
            self.stats["fcl"] += int(far.size)
            Jp = self._point_jac(K, b[far], frame1[far], P1)
            G[far] = np.einsum("mc,mcn->mn", N, Jp)  # d(margin - d)/dx = n^T (J_p1 - J_p2)
            mv = np.flatnonzero(frame2[far] >= 0)
            if mv.size:
                m2 = far[mv]
                Jp2 = self._point_jac(K, b[m2], frame2[m2], P2[mv])
                G[m2] -= np.einsum("mc,mcn->mn", N[mv], Jp2)
        # slots: per slice the S largest values (order statistics stay continuous in x)
        order = np.lexsort((-val, b))
        bs = b[order]
        first = np.searchsorted(bs, bs, side="left")
        rank = np.arange(M) - first
        keep = rank < S
        sel = order[keep]
        y[bs[keep], rank[keep]] = val[sel]
        J[bs[keep], rank[keep]] = G[sel]
        self.stats["overflow"] = self.stats.get("overflow", 0) + int((~keep & (val[order] > 0)).sum())
        return y, J

    def _shape2(self, kind, o, b, RL, cL, RO, cO):
        """Pose and half extents of the second shape of each pair (an object, or a link for kind 3)."""
        link = kind == 3
        il, io = np.where(link, o, 0), np.where(link, 0, o)
        R2 = np.where(link[:, None, None], RL[b, il], RO[b, io])
        c2 = np.where(link[:, None], cL[b, il], cO[b, io])
        h2 = np.where(link[:, None], self.link_half[il], self.obj_half[io])
        return R2, c2, h2

    def _shape1(self, kind, i, b, RL, cL, RO, cO):
        """Pose and half extents of the moving shape of each pair (a link or the held object)."""
        link = kind != 1
        il, io = np.where(link, i, 0), np.where(link, 0, i)
        R1 = np.where(link[:, None, None], RL[b, il], RO[b, io])
        c1 = np.where(link[:, None], cL[b, il], cO[b, io])
        h1 = np.where(link[:, None], self.link_half[il], self.obj_half[io])
        return R1, c1, h1

    @staticmethod
    def _point_jac(K: KinState, b, f, P) -> np.ndarray:
        return K.point_jac(b, f, P)  # (M, 3, n)

    @staticmethod
    def _ang_jac(K: KinState, b, f) -> np.ndarray:
        return K.ang_jac(f, b)

    def signed_distance(self, kind: int, i: int, o: int, b: int, RL, cL, RO, cO) -> float:
        """One pair's signed distance as the feature sees it (fcl when separated, SAT when touching)."""
        kk, ii, bb = np.array([kind]), np.array([i]), np.array([b])
        R1, c1, h1 = self._shape1(kk, ii, bb, RL, cL, RO, cO)
        R2, c2, h2 = self._shape2(kk, np.array([o]), bb, RL, cL, RO, cO)
        gap = _sat_lower_bound(R1, c1, h1, R2, c2, h2)[0]
        if gap <= self.contact_tol:
            return float(gap)
        return self.distance(kind, i, o, RL, cL, RO, cO, b)[0]

    def min_distances(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Brute force (no culling): per slice the minimum signed distance over all
        relevant pairs, and over the contact pairs (held object on a supporter, robot
        at the object it grasps or releases) separately (checking, not optimizing)."""
        _, RL, cL, RO, cO, h, rows = self.poses(X, t)
        B, L, O = RL.shape[0], RL.shape[1], RO.shape[1]
        dmin = np.full(B, np.inf)
        cmin = np.full(B, np.inf)
        for bb in range(B):
            for o in range(O):
                if o == h[bb]:
                    continue
                touching = self.schedule.touch is not None and self.schedule.touch[rows[bb], o]
                for i in range(L):
                    d = self.signed_distance(0, i, o, bb, RL, cL, RO, cO)
                    if touching:
                        cmin[bb] = min(cmin[bb], d)
                    else:
                        dmin[bb] = min(dmin[bb], d)
                if h[bb] >= 0:
                    d = self.signed_distance(1, int(h[bb]), o, bb, RL, cL, RO, cO)
                    if self.schedule.contact[rows[bb], o]:
                        cmin[bb] = min(cmin[bb], d)
                    else:
                        dmin[bb] = min(dmin[bb], d)
        return dmin, cmin

    def clearance(self, X: np.ndarray, t: np.ndarray) -> tuple[float, float]:
        """(min signed distance over non-contact pairs, min over contact pairs) for a
        whole trajectory, with the exact culling of the feature (a culled pair is at
        least ``margin`` away, so the first value is capped at ``margin``) and no slot
        limit: verifies a solution even where more pairs were close than slots."""
        _, RL, cL, RO, cO, h, rows = self.poses(X, t)
        b, kind, i, o, _ = self.pairs(RL, cL, RO, cO, h, rows)
        dmin, cmin = float(self.margin), float("inf")
        for m in range(b.size):
            d = self.signed_distance(int(kind[m]), int(i[m]), int(o[m]), int(b[m]), RL, cL, RO, cO)
            S = self.schedule
            if (kind[m] == 1 and S.contact[rows[b[m]], o[m]]) or (
                kind[m] == 0 and S.touch is not None and S.touch[rows[b[m]], o[m]]
                and self.link_grasp[i[m]]
            ):
                cmin = min(cmin, d)
            else:
                dmin = min(dmin, d)
        return dmin, cmin
