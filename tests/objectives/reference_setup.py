"""Straightforward (slow) reference versions of level 1's setup code, kept only so
tests can check that the vectorized constructors build exactly the same arrays.

These are the implementations the project used before the setup was vectorized
(loops per object, per row and per entry), trimmed to what they compute.
"""

from __future__ import annotations

import numpy as np

from hybrid.objectives.geometry import BOX
from hybrid.objectives.stability import CAPSULE, DISC, RECT


def exclusive_subtree(space, y: int) -> list[int]:
    """Y plus every object all of whose supporters are (transitively) in that set."""
    group = {y}
    changed = True
    sups = {space.index[x]: [space.index[s] for s in ss] for x, ss in space.supports.items()}
    while changed:
        changed = False
        for z, ss in sups.items():
            if z not in group and ss and all(s in group for s in ss):
                group.add(z)
                changed = True
    return sorted(group)


def stability_arrays(space, margin: float = 0.005) -> dict[str, np.ndarray]:
    """StabilityBlock's groups, weights, regions and entries, one group / row at a time."""
    N = space.n
    area = np.where(space.code == BOX, 4.0, np.pi) * space.half[:, 0] * space.half[:, 1]
    vol = area * space.height
    fixed = space.col[:, 0] < 0
    W, kind, reg, rho, hx, hy = [], [], [], [], [], []
    for name, ss in sorted(space.supports.items()):
        y = space.index[name]
        if fixed[y] or len(ss) > 2:
            continue
        s_idx = [space.index[s] for s in ss]
        grp = exclusive_subtree(space, y)
        w = np.zeros(N)
        w[grp] = vol[grp] / vol[grp].sum()
        if len(s_idx) == 1:
            x = s_idx[0]
            inner = y if area[y] <= area[x] else x
            if space.code[inner] == BOX:
                kind.append(RECT)
                hx.append(space.half[inner, 0] - margin)
                hy.append(space.half[inner, 1] - margin)
                rho.append(0.0)
            else:
                kind.append(DISC)
                rho.append(space.half[inner, 0] - margin)
                hx.append(0.0), hy.append(0.0)
            reg.append((inner, inner))
        else:
            a, b = s_idx
            kind.append(CAPSULE)
            rho.append(min(space.half[a].min(), space.half[b].min()) - margin)
            hx.append(0.0), hy.append(0.0)
            reg.append((a, b))
        W.append(w)
    G = len(kind)
    Wm = np.array(W).reshape(G, N)
    kind_ = np.array(kind, np.int64)
    reg_ = np.array(reg, np.int64).reshape(G, 2)
    nrow = np.where(kind_ == RECT, 4, 1)
    row_group = np.repeat(np.arange(G), nrow)
    row_sub = np.concatenate([np.arange(k) for k in nrow]) if G else np.zeros(0, np.int64)
    er, eo, ec = [], [], []
    for r in range(row_group.size):
        g = row_group[r]
        objs = sorted(set(np.flatnonzero(Wm[g]).tolist()) | set(reg_[g].tolist()))
        for o in objs:
            er += [r, r]
            eo += [o, o]
            ec += [0, 1]
        if kind_[g] == RECT:
            er.append(r), eo.append(int(reg_[g, 0])), ec.append(2)
    return {"W": Wm, "kind": kind_, "reg": reg_, "rho": np.maximum(np.array(rho, float), 1e-4),
            "hx": np.maximum(np.array(hx, float), 1e-4), "hy": np.maximum(np.array(hy, float), 1e-4),
            "row_group": row_group, "row_sub": row_sub, "ent_row": np.array(er, np.int64),
            "ent_obj": np.array(eo, np.int64), "ent_coord": np.array(ec, np.int64)}


def spread_entries(groups) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """SpreadBlock's (row, member position, coordinate) per entry, one group at a time."""
    sizes = np.array([len(g) for g in groups])
    er, ek, ec = [], [], []
    start = np.concatenate([[0], np.cumsum(sizes)])
    for g in range(len(groups)):
        rows = np.arange(start[g], start[g + 1])
        rr, kk = np.meshgrid(rows, np.arange(start[g], start[g + 1]), indexing="ij")
        er.append(np.repeat(rr.ravel(), 2))
        ek.append(np.repeat(kk.ravel(), 2))
        ec.append(np.tile([0, 1], rr.size))
    return np.concatenate(er), np.concatenate(ek), np.concatenate(ec)


def offset_arrays(anchors, groups, weights, n: int) -> dict[str, np.ndarray]:
    """OffsetBlock's coefficient matrix and entries, one anchor at a time."""
    w = np.asarray(weights, float)
    A = np.zeros((len(anchors), n))
    for a, (an, g) in enumerate(zip(anchors, groups)):
        g = np.asarray(g, np.int64)
        A[a, an] += 1.0
        np.add.at(A[a], g, -1.0 / g.size)
    A = w[:, None] * A
    er, eo, ec, ev = [], [], [], []
    for a in range(len(anchors)):
        objs = np.flatnonzero(A[a])
        for c in (0, 1):
            er.append(np.full(objs.size, 3 * a + c))
            eo.append(objs)
            ec.append(np.full(objs.size, c))
            ev.append(A[a, objs])
    cat = (lambda L, dt: np.concatenate(L).astype(dt) if L else np.zeros(0, dt))
    return {"A": A, "ent_row": cat(er, np.int64), "ent_obj": cat(eo, np.int64),
            "ent_coord": cat(ec, np.int64), "vals": cat(ev, float)}


def tower_groups(space, p) -> tuple[list, list, list, list, list]:
    """tower_blocks' spread groups / weights and offset anchors / groups / weights."""
    s_groups, s_w, anchors, o_groups, o_w = [], [], [], [], []
    for y in space.names:
        sup = [space.index[s] for s in space.supports.get(y, ())]
        iy = space.index[y]
        if len(sup) >= 2:
            s_groups.append(sup), s_w.append(p.spread_below)
            anchors.append(iy), o_groups.append(sup), o_w.append(p.center_below)
        elif len(sup) == 1 and (space.code[iy] == BOX or p.align_single_all):
            anchors.append(iy), o_groups.append(sup), o_w.append(p.align_single)
    children = space.children()
    for x in space.names:
        kids = [space.index[k] for k in children.get(x, ())]
        ix = space.index[x]
        if len(kids) >= 2:
            s_groups.append(kids), s_w.append(p.spread_above)
            anchors.append(ix), o_groups.append(kids), o_w.append(p.center_above)
        elif len(kids) == 1 and space.code[ix] == BOX:
            anchors.append(ix), o_groups.append(kids), o_w.append(p.align_single)
    return s_groups, s_w, anchors, o_groups, o_w


def untangle(block, P: np.ndarray, movable: np.ndarray, min_dist: float = 5e-3,
             step: float = 0.01) -> np.ndarray:
    """SeparationBlock.untangle as a walk over every pair in order."""
    P = P.copy()
    for q in range(block.m):
        a, b = int(block.a[q]), int(block.b[q])
        if np.hypot(*(P[b, :2] - P[a, :2])) >= min_dist:
            continue
        ang = 2.399963229728653 * (q + 1)
        u = step * np.array([np.cos(ang), np.sin(ang)])
        if movable[b]:
            P[b, :2] += u
        elif movable[a]:
            P[a, :2] -= u
    return P
