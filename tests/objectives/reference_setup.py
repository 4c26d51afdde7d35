"""Straightforward (slow) reference versions of level 1's setup code, kept only so
tests can check that the vectorized constructors build exactly the same arrays.

These are the implementations the project used before the setup was vectorized
(loops per object, per row and per entry), trimmed to what they compute.
"""

from __future__ import annotations

import numpy as np

from hybrid.lgp.level1.geometry import BOX
from hybrid.lgp.level1.stability import CAPSULE, DISC, RECT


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
    """stable_structure_blocks' spread groups / weights and offset anchors / groups / weights."""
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


def build_space_fields(structure, geometry) -> dict:
    """build_space's names, columns, heights and mismatches, through the structure's
    own (recursive) depths and numpy per object."""
    held = structure.held
    movable = set(structure.movable) - ({held} if held else set())
    build: set[str] = set()
    stack = sorted(movable)
    while stack:
        x = stack.pop()
        if x in build:
            continue
        build.add(x)
        stack.extend(structure.supporters(x))
    depth = structure.depth
    names = tuple(sorted(build, key=lambda x: (depth.get(x, 1), x)))
    index = {x: i for i, x in enumerate(names)}
    N = len(names)
    bodies = [geometry[x] for x in names]
    code = np.array([b.code for b in bodies], dtype=np.int8)
    height = np.array([b.height for b in bodies], float)
    P0 = np.array([b.position for b in bodies], float).reshape(N, 3)
    supports = {x: tuple(structure.supporters(x)) for x in names if structure.supporters(x)}
    col = -np.ones((N, 3), dtype=np.int64)
    mismatch: list[str] = []
    k = 0
    for i, x in enumerate(names):
        if x not in movable or bodies[i].fixed:
            continue
        col[i, 0], col[i, 1] = k, k + 1
        k += 2
        if code[i] == BOX:
            col[i, 2] = k
            k += 1
        sup = supports.get(x, ())
        if sup:
            tops = np.array([P0[index[s], 2] + 0.5 * height[index[s]] for s in sup])
            if tops.max() - tops.min() > 1e-4:
                mismatch.append(f"'{x}' rests on {list(sup)} whose tops differ "
                                f"({', '.join(f'{t:.3f}' for t in tops)} m)")
            P0[i, 2] = tops.max() + 0.5 * height[i]
    return {"names": names, "col": col, "P0": P0, "dim": k, "supports": supports, "mismatch": mismatch,
            "depth": tuple(depth[x] for x in names)}


def support_pairs(space) -> tuple[np.ndarray, np.ndarray]:
    area = np.where(space.code == BOX, 4.0, np.pi) * space.half[:, 0] * space.half[:, 1]
    inner, outer = [], []
    for y in space.names:
        for x in space.supports.get(y, ()):
            iy, ix = space.index[y], space.index[x]
            if area[iy] <= area[ix]:
                inner.append(iy), outer.append(ix)
            else:
                inner.append(ix), outer.append(iy)
    return np.array(inner, np.int64), np.array(outer, np.int64)


def sharing_pairs(space) -> tuple[np.ndarray, np.ndarray]:
    pairs: set[tuple[int, int]] = set()
    for kids in space.children().values():
        idx = sorted(space.index[k] for k in kids)
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                pairs.add((idx[a], idx[b]))
    ps = sorted(pairs)
    return np.array([p[0] for p in ps], np.int64), np.array([p[1] for p in ps], np.int64)


def level_pairs(space, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    lo = space.P0[:, 2] - 0.5 * space.height
    hi = space.P0[:, 2] + 0.5 * space.height
    over = (np.minimum(hi[:, None], hi[None, :]) - np.maximum(lo[:, None], lo[None, :])) > tol
    touching = np.zeros_like(over)
    for y, xs in space.supports.items():
        for x in xs:
            touching[space.index[y], space.index[x]] = touching[space.index[x], space.index[y]] = True
    fixed = space.col[:, 0] < 0
    ok = over & ~touching & ~(fixed[:, None] & fixed[None, :])
    a, b = np.nonzero(np.triu(ok, 1))
    return a.astype(np.int64), b.astype(np.int64)


def csr_pattern(nlp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(target, indices, indptr) of PsiNLP's CSR map, by np.unique."""
    offs = np.cumsum([0] + [b.n_rows for b in nlp.blocks])
    rows = np.concatenate([np.zeros(0, np.int64)] + [b.ent_row + lo for b, lo in zip(nlp.blocks, offs[:-1])])
    cols = np.concatenate([np.zeros(0, np.int64)] + [nlp.space.col[b.ent_obj, b.ent_coord] for b in nlp.blocks])
    keep = np.flatnonzero(cols >= 0)
    dim = max(nlp.dim, 1)
    uniq, target = np.unique(rows[keep].astype(np.int64) * dim + cols[keep], return_inverse=True)
    full = np.full(rows.size, uniq.size, np.int64)
    full[keep] = target.ravel()
    indptr = np.searchsorted(uniq // dim, np.arange(int(offs[-1]) + 1)).astype(np.int32)
    return full, (uniq % dim).astype(np.int32), indptr


def naive_start(space) -> np.ndarray:
    """hybrid.lgp.level1.starts.naive_start with numpy rows per object."""
    import math

    from hybrid.lgp.level1.starts import _ROT_JITTER

    P = space.P0.copy()
    yaw = np.zeros(space.n)
    yaw[space.col[:, 2] < 0] = space.yaw0[space.col[:, 2] < 0]
    kids = space.children()
    var = set(space.variables)
    slots: dict[str, np.ndarray] = {}
    for x in space.names:
        if x not in var:
            continue
        i = space.index[x]
        sup = [space.index[s] for s in space.supports.get(x, ())]
        if not sup:
            continue
        P[i, :2] = P[sup, :2].mean(axis=0)
        if len(sup) >= 2 and space.code[i] == BOX:
            d = P[sup[1], :2] - P[sup[0], :2]
            r = float(space.half[sup[0]].max())
            ax, ay = np.maximum(space.half[i] - r, 1e-3)
            yaw[i] = math.atan2(d[1], d[0]) - math.atan2(ay, ax)
        first = space.supports[x][0]
        sib = [k for k in kids.get(first, ()) if k in var and space.supports[k][0] == first]
        if len(sib) > 1:
            f = space.index[first]
            if first not in slots:
                r = max(float(space.half[space.index[k]].max()) for k in sib)
                ax, ay = space.half[f] - r
                loc = _grid(len(sib), 0.8 * ax, 0.8 * ay) @ _ROT_JITTER
                c, s_ = math.cos(yaw[f]), math.sin(yaw[f])
                slots[first] = P[f, :2] + loc @ np.array([[c, s_], [-s_, c]])
            if len(sup) == 1:
                P[i, :2] = slots[first][sib.index(x)]
    return space.to_x(P, yaw)


def packing_conflicts(space, tol: float = 1e-4) -> list[str]:
    """hybrid.lgp.level1.stable.packing_conflicts on numpy scalars."""
    out: list[str] = []
    a_idx, b_idx = sharing_pairs(space)
    if not a_idx.size:
        return out
    inner, outer = support_pairs(space)
    confined: dict[int, set[int]] = {}
    for i, o in zip(inner.tolist(), outer.tolist()):
        confined.setdefault(i, set()).add(o)
    for a, b in zip(a_idx.tolist(), b_idx.tolist()):
        if space.code[a] == BOX or space.code[b] == BOX:
            continue
        for z in confined.get(a, set()) & confined.get(b, set()):
            H = space.half[z]
            ra, rb = space.half[a, 0], space.half[b, 0]
            reach = np.hypot(abs(H[0] - ra) + abs(H[0] - rb), abs(H[1] - ra) + abs(H[1] - rb))
            if space.code[z] != BOX:
                reach = np.hypot(abs(H[0] - ra) + abs(H[0] - rb), abs(H[0] - ra) + abs(H[0] - rb))
            if reach < ra + rb - tol:
                out.append(f"'{space.names[a]}' and '{space.names[b]}' cannot be {ra + rb:.3f} m apart "
                           f"within '{space.names[z]}' (at most {reach:.3f} m)")
    return out


def stability_evaluate(blk, P: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """StabilityBlock.evaluate over all groups with masks and einsum."""
    from hybrid.lgp.level1.blocks import EPS_LEN

    R = blk.row_group.size
    if R == 0:
        return np.zeros(0), np.zeros(0)
    com = blk.W @ P[:, :2]
    a = P[blk.reg[:, 0], :2]
    b = P[blk.reg[:, 1], :2]
    phi_g = np.zeros(blk.G)
    dcom = np.zeros((blk.G, 2))
    da = np.zeros((blk.G, 2))
    db = np.zeros((blk.G, 2))
    e = b - a
    ee = np.einsum("ij,ij->i", e, e)
    t = np.where(ee > 1e-12, np.einsum("ij,ij->i", com - a, e) / np.maximum(ee, 1e-12), 0.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[:, None] * e
    v = com - q
    dist = np.sqrt(np.einsum("ij,ij->i", v, v) + EPS_LEN)
    n = v / dist[:, None]
    round_ = blk.kind != RECT
    phi_g[round_] = (dist - blk.rho)[round_]
    dcom[round_] = n[round_]
    da[round_] = (-(1.0 - t)[:, None] * n)[round_]
    db[round_] = (-t[:, None] * n)[round_]
    g = blk.row_group
    phi = phi_g[g].copy()
    RC, RA, RB, RY = dcom[g], da[g], db[g], np.zeros(R)
    rect = ~round_[g]
    if rect.any():
        gg = g[rect]
        c = blk.reg[gg, 0]
        cs, sn = np.cos(yaw[c]), np.sin(yaw[c])
        u = np.stack([cs, sn], axis=1)
        w = np.stack([-sn, cs], axis=1)
        sub = blk.row_sub[rect]
        axis = np.where(sub[:, None] < 2, u, w)
        dax = np.where(sub[:, None] < 2, w, -u)
        sgn = np.where(sub % 2 == 0, 1.0, -1.0)
        half = np.where(sub < 2, blk.hx[gg], blk.hy[gg])
        d = com[gg] - P[c, :2]
        phi[rect] = sgn * np.einsum("ij,ij->i", axis, d) - half
        gcom = sgn[:, None] * axis
        RC[rect], RA[rect], RB[rect] = gcom, -gcom, 0.0
        RY[rect] = sgn * np.einsum("ij,ij->i", dax, d)
    r, cc = blk.ent_row, np.minimum(blk.ent_coord, 1)
    vals = blk._ew * RC[r, cc] + blk._ea * RA[r, cc] + blk._eb * RB[r, cc]
    vals = np.where(blk.ent_coord == 2, RY[r], vals)
    return blk.scale * phi, blk.scale * vals


def _grid(k: int, ax: float, ay: float) -> np.ndarray:
    """hybrid.lgp.level1.starts._grid on numpy arrays."""
    import math

    ax, ay = max(ax, 1e-3), max(ay, 1e-3)
    nx = max(1, math.ceil(math.sqrt(k * ax / ay)))
    ny = math.ceil(k / nx)
    i = np.arange(k)
    gx = -ax + 2 * ax * ((i % nx) + 0.5) / nx
    gy = -ay + 2 * ay * ((i // nx) + 0.5) / ny
    return np.stack([gx, gy], axis=1)
