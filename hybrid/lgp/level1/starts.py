"""Where level 1's solver starts: deterministic and random layouts of an end space.

Why a module of their own: the starts are heuristics about layouts (an object
over its supporters, siblings on a grid), not part of psi or of a solver, and
they read the space only through :class:`~hybrid.lgp.level1.space.EndSpace`'s
named views (poses, masks, footprints, supporters), never its index arrays.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hybrid.lgp.level1.geometry import fit_yaw
from hybrid.lgp.level1.space import EndSpace

_ROT_JITTER = np.array([[math.cos(0.15), math.sin(0.15)], [-math.sin(0.15), math.cos(0.15)]])


def _grid(k: int, ax: float, ay: float) -> np.ndarray:
    """k cell centres of a near-square grid over the rectangle [-ax, ax] x [-ay, ay]
    (Python floats for the few cells: the same operations as on numpy arrays)."""
    ax, ay = max(ax, 1e-3), max(ay, 1e-3)
    nx = max(1, math.ceil(math.sqrt(k * ax / ay)))
    ny = math.ceil(k / nx)
    return np.array([(-ax + 2 * ax * ((i % nx) + 0.5) / nx, -ay + 2 * ay * ((i // nx) + 0.5) / ny)
                     for i in range(k)], float).reshape(k, 2)


def naive_start(space: EndSpace) -> np.ndarray:
    """Each placed object over its supporters' centroid; k > 1 objects on one
    supporter on a grid over the supporter's area shrunk by their size (in the
    supporter's frame), so they start apart and the warm start's linearized
    separations point where there is room; yaw 0 (a box alone in a container's
    floor that it fits only turned: turned, see
    :func:`~hybrid.lgp.level1.geometry.fit_yaw`).

    Objects are visited supporters first (a centroid uses the supporters' own
    start positions). The walk runs on Python floats, not numpy rows: per object
    it is a handful of scalar operations, where numpy's per-call overhead made it
    ~10 us per object (the same IEEE operations in the same order, so the same x0)."""
    n = space.n
    P, yaw0 = space.initial_poses()
    px, py = P[:, 0].tolist(), P[:, 1].tolist()
    yaw = np.where(space.turning, 0.0, yaw0).tolist()
    var = space.placed.tolist()
    sups = [space.supporters(i) for i in range(n)]
    # siblings of an object on its first supporter f: the placed objects whose first
    # supporter is f, in index order (space.children() order)
    sibs: dict[int, list[int]] = {}
    for k in range(n):
        if var[k] and sups[k]:
            sibs.setdefault(sups[k][0], []).append(k)
    box = space.is_box.tolist()
    foot = space.footprint()
    half = foot.tolist()
    hmax = foot.max(axis=1).tolist()
    slots: dict[int, list[list[float]]] = {}
    for i in range(n):
        sup = sups[i]
        if not var[i] or not sup:
            continue
        if len(sup) == 1:
            px[i], py[i] = px[sup[0]], py[sup[0]]
        else:
            sx, sy = px[sup[0]], py[sup[0]]
            for s in sup[1:]:
                sx += px[s]
                sy += py[s]
            px[i], py[i] = sx / len(sup), sy / len(sup)
            if box[i]:  # diagonal along its first two posts
                dx, dy = px[sup[1]] - px[sup[0]], py[sup[1]] - py[sup[0]]
                r = hmax[sup[0]]
                ax, ay = max(half[i][0] - r, 1e-3), max(half[i][1] - r, 1e-3)
                yaw[i] = math.atan2(dy, dx) - math.atan2(ay, ax)
        f = sup[0]
        sib = sibs[f]
        if len(sib) > 1:
            if f not in slots:
                r = max([hmax[k] for k in sib])
                ax, ay = half[f][0] - r, half[f][1] - r
                loc = _grid(len(sib), 0.8 * ax, 0.8 * ay) @ _ROT_JITTER  # break symmetry
                c, s_ = math.cos(yaw[f]), math.sin(yaw[f])
                slots[f] = (np.array([px[f], py[f]]) + loc @ np.array([[c, s_], [-s_, c]])).tolist()
            if len(sup) == 1:
                px[i], py[i] = slots[f][sib.index(i)]
    P[:, 0], P[:, 1] = px, py
    geo = space.geometry
    if geo is not None and space.container.any():  # a box in a narrow floor: turned to fit
        turning, cont = space.turning.tolist(), space.container.tolist()
        for i in range(n):
            if turning[i] and len(sups[i]) == 1 and cont[sups[i][0]]:
                yaw[i] = fit_yaw(geo[space.names[i]], geo[space.names[sups[i][0]]], yaw[i])
    return space.to_x(P, np.array(yaw, float))


def random_start(space: EndSpace, rng: np.random.Generator) -> np.ndarray:
    """The 2015 code's start: relative offsets uniform in +-0.1 m, yaw uniform."""
    P, yaw = space.initial_poses()
    var = set(space.variables)
    box = space.is_box
    for x in space.names:
        if x not in var:
            continue
        i = space.index[x]
        sup = [space.index[s] for s in space.supports.get(x, ())]
        if sup:
            P[i, :2] = P[sup, :2].mean(axis=0) + rng.uniform(-0.1, 0.1, 2)
        if box[i]:
            yaw[i] = rng.uniform(-math.pi, math.pi)
    return space.to_x(P, yaw)


def untangle(nlp: Any, space: EndSpace, x: np.ndarray) -> np.ndarray:
    """``x`` with coincident separation pairs pushed apart (the blocks that can, see
    :meth:`hybrid.lgp.level1.blocks.Block.untangle`); other NLPs pass through."""
    blocks = [b for b in getattr(nlp, "blocks", ()) if b.can_untangle]
    if not blocks or not space.n:
        return x
    P, yaw = space.pose_arrays(x)
    movable = space.placed
    for b in blocks:
        P = b.untangle(P, movable)
    return space.to_x(P, yaw)
