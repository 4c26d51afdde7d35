"""A stable structure as psi blocks: what any objective that builds on supports reuses.

Why a block set of its own, not the tower's: "every placed object stays on its
supports, objects do not interpenetrate, loads balance" is what makes an end
state physically meaningful for *any* objective over stacked objects (the tower's
height, the cup's height, a shelf's contents); only the reward and any extra
terms are the objective's. The rows, following the author's 2015 code
(15-LGP-endStateOptim.cpp) in order:

1. every support (X supports Y): 4 inequalities, scaled by 10, keeping the
   smaller footprint's centre inside the larger one's area shrunk by the
   smaller's half extent (radius, or a box's yaw-dependent extent), per axis;
   (ours) on a container's floor the object is always the inner one and must fit
   (no ``|.|`` around the shrunk extent: :func:`support_pairs`);
2. every object with n >= 2 supporters: ``0.3 (1 - d)`` per supporter (d its 3D
   distance to the supporters' centroid: spread them) and ``0.1 (p - centroid)``
   (3 rows); a *box* on a single supporter: ``1.0 (p - p_supporter)``;
3. the same for the objects resting directly on each object, with weights
   ``0.1 (1 - d)`` and ``1.0 (p - centroid)``; a *box* carrying a single object:
   ``1.0 (p - p_above)`` (this centres one cylinder on a board);
4. (ours) non-penetration of objects sharing a supporter, and of any two
   objects at overlapping heights (:func:`level_pairs`), see
   :class:`~hybrid.lgp.level1.blocks.SeparationBlock`; and of every placed object
   and everything standing still at overlapping heights that it does not rest on
   (walls, shelf boards, containers, movable pieces the plan never places:
   :mod:`hybrid.lgp.level1.obstacles`);
5. (ours) static stability: the centre of mass of each object and what rests
   only on it stays inside its support region
   (:class:`~hybrid.lgp.level1.stability.StabilityBlock`); ``stability=false``
   gives the paper's psi exactly.

Where the code and the paper's prose differ, the code wins: "above" means
directly on top (not transitively), and single-support centring only applies
when the aligned object (the upper in 2, the lower in 3) is a box
(``align_single_all=true`` applies 2 to every shape, as the prose reads). The rows
are grouped by kind, the cost terms first (spreads, centrings, then supports,
separations, stability), so that each row type is one contiguous run; ordering
does not change the NLP. The spread and centring weights set to 0 leave only the
constraints (the cup objective's ``stability=false``).

:func:`packing_conflicts` proves some structures infeasible from the index
arrays alone, before anything is optimized (an objective's ``precheck``).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from hybrid.lgp.level1.blocks import Block, OffsetBlock, SeparationBlock, SpreadBlock, SupportBlock
from hybrid.lgp.level1.geometry import BOX
from hybrid.lgp.level1.space import EndSpace


@dataclass
class StructureParams:
    """Weights and switches of :func:`stable_structure_blocks` (objectives expose them as options)."""

    support_scale: float = 10.0
    spread_below: float = 0.3
    center_below: float = 0.1
    align_single: float = 1.0
    spread_above: float = 0.1
    center_above: float = 1.0
    align_single_all: bool = False  # True: the prose's "an object on one supporter" for every
    # shape; False: the 2015 code, which aligns only boxes (a cylinder is centred from above)
    separation: bool = True
    separation_scale: float = 10.0
    obstacles: bool = True  # ours: placed objects clear of standing ones (obstacles.py)
    obstacle_scale: float = 10.0
    stability: bool = True  # ours: centres of mass over their supports (stability.py)
    stability_margin: float = 0.005
    stability_scale: float = 10.0


def support_pairs(space: EndSpace) -> tuple[np.ndarray, np.ndarray]:
    """(inner, outer) object indices of every support in the space (supported
    objects in index order), the inner being the smaller footprint (ties: the
    supported object is inner), except on a container's floor, where the supported
    object is always inner: it rests inside the walls, however wide it is (the
    smaller-footprint rule kept a narrow floor inside a wide object)."""
    child, sup = space.edges
    area = space.area
    first = (area[child] <= area[sup]) | space.container[sup]
    return np.where(first, child, sup), np.where(first, sup, child)


def _kids(space: EndSpace) -> list[list[int]]:
    """Per object: the indices of the objects resting directly on it, ascending."""
    kids: list[list[int]] = [[] for _ in range(space.n)]
    for z, ss in enumerate(space.sup_index):
        for s in ss:
            kids[s].append(z)
    return kids


def sharing_pairs(space: EndSpace) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of objects resting on a common supporter (each pair once, sorted)."""
    pairs: set[tuple[int, int]] = set()
    for kk in _kids(space):
        if len(kk) > 1:
            pairs.update(combinations(kk, 2))
    ps = sorted(pairs)
    return np.array([p[0] for p in ps], np.int64), np.array([p[1] for p in ps], np.int64)


def level_pairs(space: EndSpace, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of objects whose vertical extents overlap and neither rests on the
    other: they must not overlap in xy either. Objects sharing a supporter are
    such pairs, but so are two boards at the same height on different posts
    (heights are fixed by the structure, so this is decided once)."""
    lo = space.P0[:, 2] - 0.5 * space.height
    hi = space.P0[:, 2] + 0.5 * space.height
    ok = (np.minimum(hi[:, None], hi[None, :]) - np.maximum(lo[:, None], lo[None, :])) > tol
    child, sup = space.edges
    ok[child, sup] = False  # touching
    ok[sup, child] = False
    fixed = space.col[:, 0] < 0
    ok &= ~(fixed[:, None] & fixed[None, :])
    a, b = np.nonzero(ok)
    upper = a < b
    return a[upper].astype(np.int64), b[upper].astype(np.int64)


def stable_structure_blocks(space: EndSpace, p: StructureParams) -> list[Block]:
    """The blocks of a stable structure over ``space``, in the module docstring's order. Groups are
    plain index tuples (the blocks vectorize over them), built in one pass over the
    support edges."""
    inner, outer = support_pairs(space)
    blocks: list[Block] = []
    s_groups: list[tuple[int, ...]] = []
    s_w: list[float] = []
    anchors: list[int] = []
    o_groups: list[tuple[int, ...]] = []
    o_w: list[float] = []
    box = (space.code == BOX).tolist()
    sups = space.sup_index
    kids: list[list[int]] = [[] for _ in range(space.n)]
    for iy, sup in enumerate(sups):  # below: supporters of y (and, by index, the kids of each)
        for s in sup:
            kids[s].append(iy)
        if len(sup) >= 2:
            s_groups.append(sup)
            s_w.append(p.spread_below)
            anchors.append(iy)
            o_groups.append(sup)
            o_w.append(p.center_below)
        elif len(sup) == 1 and (box[iy] or p.align_single_all):
            anchors.append(iy)
            o_groups.append(sup)
            o_w.append(p.align_single)
    for ix, kk in enumerate(kids):  # above: objects directly on x, ascending (as space.children())
        if len(kk) >= 2:
            s_groups.append(tuple(kk))
            s_w.append(p.spread_above)
            anchors.append(ix)
            o_groups.append(tuple(kk))
            o_w.append(p.center_above)
        elif len(kk) == 1 and box[ix]:
            anchors.append(ix)
            o_groups.append(tuple(kk))
            o_w.append(p.align_single)
    if s_groups:
        blocks.append(SpreadBlock(s_groups, np.array(s_w), space))
    if anchors:
        blocks.append(OffsetBlock(np.array(anchors, np.int64), o_groups, np.array(o_w), space))
    # the inequality blocks after the cost terms: each row type one contiguous run, which
    # the SQP takes as views instead of copying the INEQ rows' Jacobian at every point
    # (~0.25 ms a point at 60 objects)
    blocks.append(SupportBlock(inner, outer, space, p.support_scale, contain=space.container[outer]))
    if p.separation:
        a, b = level_pairs(space)
        if a.size:
            blocks.append(SeparationBlock(a, b, space, p.separation_scale))
    if p.obstacles:
        from hybrid.lgp.level1.obstacles import obstacle_blocks

        blocks += obstacle_blocks(space, scale=p.obstacle_scale)
    if p.stability:
        from hybrid.lgp.level1.stability import StabilityBlock

        blocks.append(StabilityBlock(space, p.stability_scale, p.stability_margin))
    return blocks


def packing_conflicts(space: EndSpace, separation: bool = True, tol: float = 1e-4) -> list[str]:
    """Pairs of discs that the support inequalities confine to a common object's
    shrunk area (two posts under one board, two cylinders on one board) and that
    the separation inequalities need apart, but that cannot be far enough apart
    even at opposite corners: a structural proof of infeasibility, found without
    optimizing. (Necessary, not sufficient: three discs can fail pairwise-fine.)"""
    if not separation:
        return []
    out: list[str] = []
    box = (space.code == BOX).tolist()
    # the sharing pairs of two discs (boxes never conflict here), in sharing_pairs' order
    pairs: set[tuple[int, int]] = set()
    for kk in _kids(space):
        discs = [k for k in kk if not box[k]]
        if len(discs) > 1:
            pairs.update(combinations(discs, 2))
    if not pairs:
        return out
    inner, outer = support_pairs(space)
    confined: dict[int, set[int]] = {}
    for i, o in zip(inner.tolist(), outer.tolist()):
        confined.setdefault(i, set()).add(o)
    half = space.half.tolist()
    empty: set[int] = set()
    for a, b in sorted(pairs):
        for z in confined.get(a, empty) & confined.get(b, empty):
            H = half[z]
            ra, rb = half[a][0], half[b][0]
            if box[z]:
                reach = np.hypot(abs(H[0] - ra) + abs(H[0] - rb), abs(H[1] - ra) + abs(H[1] - rb))
            else:  # round outer: the square approximation
                reach = np.hypot(abs(H[0] - ra) + abs(H[0] - rb), abs(H[0] - ra) + abs(H[0] - rb))
            if reach < ra + rb - tol:
                out.append(f"'{space.names[a]}' and '{space.names[b]}' cannot be {ra + rb:.3f} m apart "
                           f"within '{space.names[z]}' (at most {reach:.3f} m)")
    return out
