"""Collision avoidance across kinematic switches: one accumulated row per time slice.

Feature value at slice t: sum over relevant pairs of max(0, margin - d) with d
the fcl signed distance (rai's "accumulated collisions"), used as an INEQ term
(<= 0). One row per slice keeps the Jacobian pattern fixed (the slice's n
columns) no matter which pairs are close, so the banded pattern analysis is
done once. The gradient of a pair is n^T J_p1 from the witness point p1 on the
moving shape, n = (p2 - p1)/d (measured to match finite differences).

Which shapes are where at slice t follows the manipulation schedule (paper
section 4.2): the held object rides on the manipulation frame; every other
object sits at its last placement (a constant). Pairs: robot links x objects
(except the held one, which is in the hand) and held object x other objects.
Between the held object and its pick and place supporters the margin is 0:
touching there is the intended contact, penetration is not.

Cost: pairs are culled by a bounding-sphere test and then by a separating-axis
lower bound on oriented boxes (exact lower bounds of the distance, so a culled
pair truly contributes 0); only survivors go to fcl (~18 us per query from Python).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from hybrid.komo.kin import MANIP, Chain, KinState
from hybrid.world.collision import fcl_geometry, pair_distance


@dataclass
class Body:
    """A scene object for KOMO: shape, size (box full sizes, cylinder (r, h)), pose."""

    name: str
    shape: str
    size: tuple[float, ...]
    R: np.ndarray
    p: np.ndarray
    fixed: bool = False

    @property
    def half(self) -> np.ndarray:
        if self.shape == "box":
            return np.asarray(self.size, float) / 2
        r, h = self.size
        return np.array([r, r, h / 2])

    @property
    def radius(self) -> float:
        return float(np.linalg.norm(self.half))


@dataclass
class Schedule:
    """Who is held when, and where every object rests, for slices -k..T-1 (row t + k)."""

    holder: np.ndarray  # (Tk,) object index held at the slice, -1 = none
    R: np.ndarray  # (Tk, O, 3, 3) pose of each object when not held (last placement)
    p: np.ndarray  # (Tk, O, 3)
    contact: np.ndarray  # (Tk, O) bool: margin 0 between the held object and this one
    k: int


def _sat_lower_bound(R1, c1, h1, R2, c2, h2) -> np.ndarray:
    """Lower bound of the distance between oriented boxes (M,...) from the 6 face axes."""
    D = c2 - c1
    C = np.swapaxes(R1, -1, -2) @ R2  # (M, 3, 3)
    aC = np.abs(C)
    g1 = np.abs(np.einsum("mji,mj->mi", R1, D)) - h1 - np.einsum("mji,mi->mj", aC, h2)
    g2 = np.abs(np.einsum("mji,mj->mi", R2, D)) - h2 - np.einsum("mij,mi->mj", aC, h1)
    return np.maximum(g1.max(axis=1), g2.max(axis=1))


@dataclass
class Collisions:
    """Accumulated penetration of the margin per slice (dim 1): use as INEQ, order 0."""

    chain: Chain
    bodies: list[Body]
    schedule: Schedule
    margin: float = 0.02
    dim: int = 1
    stats: dict = field(default_factory=lambda: {"candidates": 0, "fcl": 0})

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
        self.link_obj = [fcl.CollisionObject(fcl_geometry(s.shape, s.size), fcl.Transform()) for _, s in links]
        self.obj_half = np.array([b.half for b in self.bodies]).reshape(-1, 3)
        self.obj_obj = [fcl.CollisionObject(fcl_geometry(b.shape, b.size), fcl.Transform()) for b in self.bodies]

    # -- geometry at a batch of slices ------------------------------------------------
    def poses(self, X: np.ndarray, t: np.ndarray, K: KinState | None = None):
        K = self.chain.fk(X) if K is None else K
        S = self.schedule
        rows = t + S.k
        Rf, pf = K.R[:, self.link_frame], K.p[:, self.link_frame]
        RL = Rf @ self.link_R
        cL = pf + np.einsum("blij,lj->bli", Rf, self.link_t)
        RO, cO = S.R[rows].copy(), S.p[rows].copy()
        h = S.holder[rows]
        hb = np.flatnonzero(h >= 0)
        RO[hb, h[hb]] = K.R[hb, self.fm]
        cO[hb, h[hb]] = K.p[hb, self.fm]
        return K, RL, cL, RO, cO, h, rows

    def pairs(self, RL, cL, RO, cO, h, rows, margin_extra: float = 0.0):
        """Candidate pairs (b, kind, i, o, margin): kind 0 = link i vs object o, 1 = held vs o."""
        S = self.schedule
        B, L, O = RL.shape[0], RL.shape[1], RO.shape[1]
        rL = np.linalg.norm(self.link_half, axis=1)
        rO = np.linalg.norm(self.obj_half, axis=1)
        out = []
        # links x objects (not the held one)
        d = np.linalg.norm(cL[:, :, None] - cO[:, None, :], axis=-1) - rL[None, :, None] - rO[None, None, :]
        ok = d < self.margin + margin_extra
        ok &= np.arange(O)[None, None, :] != h[:, None, None]
        b, i, o = np.nonzero(ok)
        if b.size:
            lb = _sat_lower_bound(RL[b, i], cL[b, i], self.link_half[i], RO[b, o], cO[b, o], self.obj_half[o])
            keep = lb < self.margin + margin_extra
            b, i, o = b[keep], i[keep], o[keep]
            out.append((b, np.zeros_like(b), i, o, np.full(b.size, self.margin)))
        # held object x other objects
        hb = np.flatnonzero(h >= 0)
        if hb.size:
            hh = h[hb]
            d = np.linalg.norm(cO[hb, hh][:, None] - cO[hb], axis=-1) - rO[hh][:, None] - rO[None, :]
            mar = np.where(S.contact[rows[hb]], 0.0, self.margin)
            ok = (d < mar + margin_extra) & (np.arange(O)[None, :] != hh[:, None])
            j, o = np.nonzero(ok)
            if j.size:
                bb, hj = hb[j], hh[j]
                lb = _sat_lower_bound(RO[bb, hj], cO[bb, hj], self.obj_half[hj], RO[bb, o], cO[bb, o], self.obj_half[o])
                keep = lb < mar[j, o] + margin_extra
                out.append((bb[keep], np.ones(int(keep.sum()), np.int64), hj[keep], o[keep], mar[j, o][keep]))
        if not out:
            e = np.zeros(0, np.int64)
            return e, e, e, e, np.zeros(0)
        return tuple(np.concatenate(c) for c in zip(*out))

    def distance(self, kind, i, o, RL, cL, RO, cO, b):
        """fcl signed distance and witness points of one candidate pair."""
        if kind == 0:
            o1 = self.link_obj[i]
            o1.setTransform(fcl.Transform(RL[b, i], cL[b, i]))
        else:
            o1 = self.obj_obj[i]
            o1.setTransform(fcl.Transform(RO[b, i], cO[b, i]))
        o2 = self.obj_obj[o]
        o2.setTransform(fcl.Transform(RO[b, o], cO[b, o]))
        return pair_distance(o1, o2)

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.evaluate_fk(self.chain.fk(X), X, t)

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        K, RL, cL, RO, cO, h, rows = self.poses(X, t, K)
        B, n = X.shape[0], self.chain.n
        y = np.zeros((B, 1))
        J = np.zeros((B, 1, n))
        b, kind, i, o, mar = self.pairs(RL, cL, RO, cO, h, rows)
        self.stats["candidates"] += int(b.size)
        act_b, act_f, act_p, act_n = [], [], [], []
        for m in range(b.size):
            bm, km, im, om = int(b[m]), int(kind[m]), int(i[m]), int(o[m])
            d, p1, p2 = self.distance(km, im, om, RL, cL, RO, cO, bm)
            self.stats["fcl"] += 1
            if d >= mar[m]:
                continue
            y[bm, 0] += mar[m] - d
            diff = p2 - p1
            if abs(d) > 1e-9:
                nrm = diff / d
            else:
                c1 = cL[bm, im] if km == 0 else cO[bm, im]
                nrm = cO[bm, om] - c1
                nrm = nrm / max(np.linalg.norm(nrm), 1e-12)
            act_b.append(bm)
            act_f.append(int(self.link_frame[im]) if km == 0 else self.fm)
            act_p.append(p1)
            act_n.append(nrm)
        if act_b:
            ab = np.array(act_b)
            af = np.array(act_f)
            P = np.array(act_p)
            N = np.array(act_n)
            lin = np.cross(K.axes[ab], P[:, None, :] - K.anchors[ab])  # (M, n, 3)
            Jp = np.where(K.rot[None, :, None], lin, K.axes[ab]) * K.anc[af][..., None]
            contrib = np.einsum("mc,mnc->mn", N, Jp)  # d(margin - d)/dx = n^T J_p1
            np.add.at(J[:, 0, :], ab, contrib)
        return y, J

    def min_distances(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Brute force (no culling): per slice the minimum signed distance over all
        relevant pairs, and over the contact pairs separately (checking, not optimizing)."""
        K, RL, cL, RO, cO, h, rows = self.poses(X, t)
        B, L, O = RL.shape[0], RL.shape[1], RO.shape[1]
        dmin = np.full(B, np.inf)
        cmin = np.full(B, np.inf)
        for bb in range(B):
            for o in range(O):
                if o == h[bb]:
                    continue
                for i in range(L):
                    dmin[bb] = min(dmin[bb], self.distance(0, i, o, RL, cL, RO, cO, bb)[0])
                if h[bb] >= 0:
                    d = self.distance(1, int(h[bb]), o, RL, cL, RO, cO, bb)[0]
                    if self.schedule.contact[rows[bb], o]:
                        cmin[bb] = min(cmin[bb], d)
                    else:
                        dmin[bb] = min(dmin[bb], d)
        return dmin, cmin
