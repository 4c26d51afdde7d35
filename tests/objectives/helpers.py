"""Hand-built structures and an independent geometric check of end-state poses.

The checker recomputes support containment and non-penetration from the 7-vector
poses alone (fcl for box pairs), without any code from hybrid.lgp.level1.blocks.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid.lgp.level1.geometry import Body
from hybrid.symbolic.kinematics import KinematicStructure

TABLE_Z = 0.58


def table() -> Body:
    return Body.box("target", 1.0, 1.0, 0.04, (0.6, 0.0, TABLE_Z), fixed=True)


def structure(supports: dict[str, tuple[str, ...]], held: str | None = None,
              movable: set[str] | None = None, extra: tuple[str, ...] = ()) -> KinematicStructure:
    mov = set(supports) if movable is None else movable
    objs = tuple(sorted(set(supports) | {y for ys in supports.values() for y in ys} | set(extra)
                        | ({held} if held else set())))
    return KinematicStructure(supports=dict(supports), held=held, movable=frozenset(mov),
                              fixed=frozenset({"target", "side"}), objects=objs)


def side_position(i: int) -> tuple[float, float, float]:
    return (-1.0 + 0.3 * (i % 5), -0.5 + 0.3 * (i // 5), 0.8)


def cyl(name: str, i: int = 0, r: float = 0.05, h: float = 0.2) -> Body:
    return Body.cylinder(name, r, h, side_position(i))


def board(name: str, sx: float, sy: float, i: int = 0, yaw: float = 0.0) -> Body:
    return Body.box(name, sx, sy, 0.02, side_position(i), yaw=yaw)


def yaw_of(q: np.ndarray) -> float:
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def corners(p: np.ndarray, yaw: float, b: Body) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    loc = np.array([[sx * b.hx, sy * b.hy] for sx in (-1, 1) for sy in (-1, 1)])
    return p[:2] + loc @ np.array([[c, s], [-s, c]])


def check_poses(ks: KinematicStructure, geo: dict[str, Body], poses: dict[str, np.ndarray],
                tol: float = 2e-3) -> list[str]:
    """Violations (empty list = fine): containment of the smaller footprint in
    the larger one for every support, equal contact heights, and no overlap of
    objects sharing a supporter (fcl distance for boxes, exact for discs)."""
    import fcl

    bad: list[str] = []
    placed = set(ks.movable) - ({ks.held} if ks.held else set())
    for y in sorted(placed):
        for x in ks.supporters(y):
            by, bx = geo[y], geo[x]
            py, px = poses[y][:3], poses[x][:3]
            if abs((py[2] - 0.5 * by.height) - (px[2] + 0.5 * bx.height)) > tol:
                bad.append(f"{y} not in contact with {x}")
            ay = (4 if by.shape == "box" else math.pi) * by.hx * by.hy
            ax = (4 if bx.shape == "box" else math.pi) * bx.hx * bx.hy
            (ni, bi, pi_), (no, bo, po) = ((y, by, poses[y]), (x, bx, poses[x])) if ay <= ax else \
                ((x, bx, poses[x]), (y, by, poses[y]))
            yo = yaw_of(po[3:]) if bo.shape == "box" else 0.0
            c, s = math.cos(yo), math.sin(yo)
            Rt = np.array([[c, s], [-s, c]])
            if bi.shape == "box":
                pts = corners(pi_[:3], yaw_of(pi_[3:]), bi)
            else:
                pts = pi_[:2] + bi.hx * np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [-1, -1],
                                                  [1, -1], [-1, 1]], float) * np.array([1.0, 1.0])
                # the square around the disc (the stated approximation for a round outer)
                if bo.shape == "box":
                    ang = np.linspace(0, 2 * math.pi, 33)
                    pts = pi_[:2] + bi.hx * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            rel = (pts - po[:2]) @ Rt.T
            # each axis: within |H - E| of the centre where E is the inner's extent
            ext_in = np.abs(rel - ((pi_[:2] - po[:2]) @ Rt.T)).max(axis=0)
            H = np.array([bo.hx, bo.hy])
            centre = (pi_[:2] - po[:2]) @ Rt.T
            lim = np.abs(H - ext_in)
            if np.any(np.abs(centre) > lim + tol):
                bad.append(f"{ni} centre outside {no}'s shrunk area: {centre} vs {lim}")
    kids: dict[str, list[str]] = {}
    for y in placed:
        for x in ks.supporters(y):
            kids.setdefault(x, []).append(y)

    def fobj(name):
        b, p = geo[name], poses[name]
        shape = fcl.Box(2 * b.hx, 2 * b.hy, b.height) if b.shape == "box" else fcl.Cylinder(b.hx, b.height)
        q = np.asarray(p[3:], float)
        return fcl.CollisionObject(shape, fcl.Transform(q, np.asarray(p[:3], float)))

    for ks_ in kids.values():
        ks_ = sorted(ks_)
        for i in range(len(ks_)):
            for j in range(i + 1, len(ks_)):
                a, b = ks_[i], ks_[j]
                req = fcl.DistanceRequest(enable_signed_distance=True)
                res = fcl.DistanceResult()
                d = fcl.distance(fobj(a), fobj(b), req, res)
                if d < -tol:
                    bad.append(f"{a} and {b} overlap (distance {d:.4f})")
    return bad


def fd_jacobian(nlp, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of the residuals, column by column: the reference the
    analytic Jacobians are checked against."""
    J = np.zeros((len(nlp.types), nlp.dim))
    for k in range(nlp.dim):
        e = np.zeros(nlp.dim)
        e[k] = eps
        J[:, k] = (nlp.evaluate(x + e)[0] - nlp.evaluate(x - e)[0]) / (2 * eps)
    return J
