"""Static stability as psi constraints: centres of mass over their supports.

The paper's psi rewards spread and centring but never asks whether the stack
above a piece balances on it, and a tall tower on single posts can end with the
load 5 cm beside a 5 cm post. This block (ours, on by default for the tower
objective; ``--objective-opt stability=false`` gives the paper's psi) adds, for
every placed object Y, an inequality keeping the centre of mass of Y and of
everything that rests *only* on Y (transitively) inside Y's support region,
shrunk by ``margin``:

- one supporter X: the smaller of the two footprints (the support inequalities
  keep it inside the larger one, so it is the contact area) — a disc
  (1 row: ``|c - p| - (r - m) <= 0``) or a box (4 rows in its frame);
- two supporters: the capsule spanned by their footprints (a board on two
  posts), radius the smaller supporter's, 1 row ``dist(c, segment) - (r - m)``;
- more supporters: not constrained (the domains here never build them).

Objects that also rest on something outside Y's subtree (a board shared with
another post) are left out of Y's group: their load splits in a way statics
alone does not fix. Masses are proportional to volume. The centre of mass is
linear in the positions, so the Jacobian is cheap: gradients of the region test
times the (constant) mass weights, plus the region's own motion.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hybrid.komo.nlp import INEQ
from hybrid.lgp.level1.blocks import EPS_LEN, Block
from hybrid.lgp.level1.geometry import BOX

DISC, RECT, CAPSULE = 0, 1, 2


def exclusive_membership(sups: Sequence[tuple[int, ...]]) -> np.ndarray:
    """(N, N) bool, ``M[y, z]``: z is in Y's exclusive subtree, i.e. z is Y or every
    supporter of z is (transitively) in it; ``sups[z]`` are z's supporters' indices
    (:attr:`~hybrid.lgp.level1.space.EndSpace.sup_index`).

    Why this shape: the fixpoint per object (grow {Y} until nothing joins) is
    O(N^2) Python work per object and was most of level 1's setup at 30 objects.
    In an order where supporters come first, one pass decides every object for
    every Y at once: z's column is its own bit OR the AND of its supporters'
    columns. Columns are Python ints used as bitsets (one AND per support edge),
    unpacked into a boolean matrix at the end."""
    N = len(sups)
    cols = [0] * N
    for z in _supporters_first(sups):
        ss = sups[z]
        if ss:
            c = cols[ss[0]]
            for s in ss[1:]:
                c &= cols[s]
            cols[z] = c | (1 << z)
        else:
            cols[z] = 1 << z
    nb = (N + 7) // 8
    if N == 0:
        return np.zeros((0, 0), bool)
    buf = np.frombuffer(b"".join(c.to_bytes(nb, "little") for c in cols), np.uint8).reshape(N, nb)
    # row z holds the bits of column z: transpose to M[y, z]
    return np.unpackbits(buf, axis=1, count=N, bitorder="little").astype(bool).T


def _group_sums(vol: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Per row g of the mask ``M``: ``vol[members].sum()`` over its members in ascending
    order, bit for bit, so the mass weights equal those of the one-group-at-a-time
    formula exactly.

    numpy sums fewer than 8 values one by one, left to right; so does a cumulative
    sum along a row of the masked volumes (the zeros of non-members add nothing,
    exactly), whose last column therefore holds those groups' sums, all rows at
    once. The few larger groups (the lower objects of tall towers), which numpy
    sums pairwise, are summed by numpy, one at a time. tests/objectives checks this
    against ``ndarray.sum``."""
    if M.size == 0:
        return np.zeros(M.shape[0])
    out = np.cumsum(np.where(M, vol, 0.0), axis=1)[:, -1]
    n = M.sum(axis=1)
    for g in np.flatnonzero(n >= 8).tolist():
        out[g] = vol[M[g]].sum()
    return out


def _supporters_first(sups: Sequence[tuple[int, ...]]) -> list[int]:
    """Object indices with every supporter before what it supports: the index order
    itself when it already is one (build_space sorts by depth), else a DFS order."""
    if all(s < z for z, ss in enumerate(sups) for s in ss):
        return list(range(len(sups)))
    order: list[int] = []
    state = [0] * len(sups)  # 0 new, 1 on the stack, 2 done
    for root in range(len(sups)):
        stack = [(root, 0)]
        while stack:
            z, k = stack.pop()
            if k == 0:
                if state[z] == 2:
                    continue
                if state[z] == 1:
                    raise ValueError("support cycle in the end space")
                state[z] = 1
            if k < len(sups[z]):
                stack.append((z, k + 1))
                stack.append((sups[z][k], 0))
            else:
                state[z] = 2
                order.append(z)
    return order


class StabilityBlock(Block):
    """One group per placed object with one or two supporters (in the order of the
    supported objects' names), its rows and Jacobian entries built with array
    operations only (no loop per row or entry: this was most of level 1's setup)."""

    has_curvature = True

    def __init__(self, space, scale: float = 10.0, margin: float = 0.005):
        N = space.n
        area = space.area
        vol = area * space.height
        fixed = (space.col[:, 0] < 0).tolist()
        index = space.index
        sup_index = space.sup_index
        ys, s0, s1 = [], [], []
        for name in sorted(space.supports):
            y = index[name]
            ss = sup_index[y]
            if fixed[y] or len(ss) > 2:
                continue
            ys.append(y)
            s0.append(ss[0])
            s1.append(ss[-1])
        ys_ = np.array(ys, np.int64)
        a, b = np.array(s0, np.int64), np.array(s1, np.int64)
        G = ys_.size
        two = a != b
        # one supporter x: the region is the smaller footprint of (y, x)
        inner = np.where(area[ys_] <= area[a], ys_, a)
        rect = ~two & (space.code[inner] == BOX)
        kind = np.where(two, CAPSULE, np.where(rect, RECT, DISC)).astype(np.int64)
        hi = space.half[inner] - margin
        hmin = space.half.min(axis=1)  # a capsule's radius: the smaller supporter's
        rho = np.where(two, np.minimum(hmin[a], hmin[b]) - margin, np.where(rect, 0.0, hi[:, 0]))
        hx = np.where(rect, hi[:, 0], 0.0)
        hy = np.where(rect, hi[:, 1], 0.0)
        reg = np.empty((G, 2), np.int64)
        reg[:, 0] = np.where(two, a, inner)
        reg[:, 1] = np.where(two, b, inner)
        M = exclusive_membership(sup_index)[ys_] if G else np.zeros((0, N), bool)
        W = np.where(M, vol / _group_sums(vol, M)[:, None], 0.0) if G else np.zeros((0, N))
        self.G = G
        self.W = W
        self.kind = kind
        self.reg = reg.reshape(G, 2)
        self.rho = np.maximum(rho.astype(float), 1e-4)
        self.hx = np.maximum(hx.astype(float), 1e-4)
        self.hy = np.maximum(hy.astype(float), 1e-4)
        self.scale = scale
        # rows: one per disc/capsule group, four per rectangle group
        nrow = np.where(self.kind == RECT, 4, 1)
        self.row_group = np.repeat(np.arange(G), nrow)
        starts = np.cumsum(nrow) - nrow
        self.row_sub = np.arange(self.row_group.size) - np.repeat(starts, nrow)
        R = self.row_group.size
        # entries: every object with weight in the row's group or moving its region, x and y
        # (objects ascending), then the region object's yaw for rectangles; as slots of a
        # (row, 2N + 1) mask read out in row-major order
        E = (W != 0.0)
        E[np.arange(G), self.reg[:, 0]] = True
        E[np.arange(G), self.reg[:, 1]] = True
        S = np.zeros((R, 2 * N + 1), bool)
        S[:, :2 * N] = np.repeat(E, 2, axis=1)[self.row_group]
        S[:, 2 * N] = (self.kind == RECT)[self.row_group]
        er, slot = np.nonzero(S)
        tail = slot == 2 * N
        eo = np.where(tail, self.reg[self.row_group[er], 0] if R else 0, slot // 2)
        ec = np.where(tail, 2, slot % 2)
        super().__init__("stability", R, INEQ, er.astype(np.int64), eo.astype(np.int64),
                         ec.astype(np.int64))
        self._N = N
        # per entry: its mass weight and whether it is the region's first / second object,
        # so evaluate() forms the Jacobian values directly (no (rows, objects, 3) array)
        eg = self.row_group[self.ent_row] if R else np.zeros(0, np.int64)
        self._ew = self.W[eg, self.ent_obj] if R else np.zeros(0)
        self._ea = (self.ent_obj == self.reg[eg, 0]).astype(float) if R else np.zeros(0)
        rect_e = self.kind[eg] == RECT if R else np.zeros(0, bool)
        # a disc's region is one object (a == b): both gradients land on it, as they should;
        # a rectangle's moves once
        self._eb = ((self.ent_obj == self.reg[eg, 1]) & ~rect_e).astype(float) if R else np.zeros(0)
        self._ec = np.minimum(self.ent_coord, 1)
        self._eyaw = self.ent_coord == 2
        self._eflat = 2 * self.ent_row + self._ec  # entry -> slot of a (rows, 2) array
        # evaluate()'s index sets: round groups (one row each) and rectangle rows
        rnd = np.flatnonzero(self.kind != RECT)
        self._gR, self._rowR = rnd, starts[rnd]
        self._WR = self.W[rnd]  # curvature()'s mass weights of the round groups
        self._aR, self._bR, self._rhoR = self.reg[rnd, 0], self.reg[rnd, 1], self.rho[rnd]
        rx = np.flatnonzero(self.kind[self.row_group] == RECT)
        gx, sub = self.row_group[rx], self.row_sub[rx]
        self._rowX, self._gX, self._cX = rx, gx, self.reg[gx, 0]
        self._useuX = sub < 2
        self._sgnX = np.where(sub % 2 == 0, 1.0, -1.0)
        self._halfX = np.where(sub < 2, self.hx[gx], self.hy[gx])

    def evaluate(self, P: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows of round (disc, capsule) and rectangle groups computed apart over
        index arrays fixed at construction (no masks over all groups), products
        written out where einsum served (the same sums, bit for bit), and the
        per-row derivatives read at each entry through flat indices."""
        R = self.row_group.size
        if R == 0:
            return np.zeros(0), np.zeros(0)
        com = self.W @ P[:, :2]  # (G, 2)
        phi = np.empty(R)
        RC = np.zeros((R, 2))  # per row: d phi / d com, / d region object a (RA) and b (RB)
        RA = np.zeros((R, 2))
        RB = np.zeros((R, 2))
        RY = np.zeros(R)  # / d yaw of a rectangle's object
        if self._rowR.size:  # discs and capsules: distance to the segment a-b (a == b for a disc)
            cR = com[self._gR]
            a = P[self._aR, :2]
            e = P[self._bR, :2] - a
            e0, e1 = e[:, 0], e[:, 1]
            ee = e0 * e0 + e1 * e1
            w = cR - a
            t = np.where(ee > 1e-12, (w[:, 0] * e0 + w[:, 1] * e1) / np.maximum(ee, 1e-12), 0.0)
            t = np.minimum(np.maximum(t, 0.0), 1.0)
            v = cR - (a + t[:, None] * e)
            v0, v1 = v[:, 0], v[:, 1]
            dist = np.sqrt((v0 * v0 + v1 * v1) + EPS_LEN)
            n = v / dist[:, None]
            rows = self._rowR
            phi[rows] = dist - self._rhoR
            RC[rows] = n
            RA[rows] = -(1.0 - t)[:, None] * n  # envelope theorem: t is optimal
            RB[rows] = -t[:, None] * n
        if self._rowX.size:  # rectangles: rows 0,1 along +-u, rows 2,3 along +-w
            rows, c, useu, sgn = self._rowX, self._cX, self._useuX, self._sgnX
            th = yaw[c]
            cs, sn = np.cos(th), np.sin(th)
            ax0, ax1 = np.where(useu, cs, -sn), np.where(useu, sn, cs)
            dx0, dx1 = np.where(useu, -sn, -cs), np.where(useu, cs, -sn)  # d axis / d theta
            d = com[self._gX] - P[c, :2]
            d0, d1 = d[:, 0], d[:, 1]
            phi[rows] = sgn * (ax0 * d0 + ax1 * d1) - self._halfX
            g0, g1 = sgn * ax0, sgn * ax1
            RC[rows, 0], RC[rows, 1] = g0, g1
            RA[rows, 0], RA[rows, 1] = -g0, -g1
            RY[rows] = sgn * (dx0 * d0 + dx1 * d1)
        f = self._eflat
        vals = self._ew * RC.ravel()[f] + self._ea * RA.ravel()[f] + self._eb * RB.ravel()[f]
        vals = np.where(self._eyaw, RY[self.ent_row], vals)
        return self.scale * phi, self.scale * vals

    def curvature(self, P: np.ndarray, yaw: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows' curvature for the SQP (see :meth:`hybrid.lgp.level1.psi.PsiNLP.curvature`):
        a disc or capsule row is ``scale * |v|``, v = com - q linear in the positions
        (q the closest point of the region's segment, held fixed), so its Hessian is
        ``scale * G^T (I - n n^T) G / |v|`` and in the plane ``I - n n^T = t t^T``:
        one rank-1 term per row, exact for discs. Why: a post's disc has a radius of
        ~1.5 cm, and without its curvature every step along an active rim was
        rejected (trust boxes of ~1e-3 m). Rectangle rows (bilinear in yaw) get none."""
        coef = np.zeros(self.n_rows)
        uvals = np.zeros(self.ent_row.size)
        on = np.flatnonzero(w[self._rowR] > 0.0)  # the rows it gives a term (c > 0)
        if not on.size:
            return uvals, coef
        # the centres of mass of every round group as evaluate() forms them (the same
        # product, so the same bits), the rest only for the rows with weight
        com = (self._WR @ P[:, :2])[on]
        a = P[self._aR[on], :2]
        e = P[self._bR[on], :2] - a
        ee = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]
        t = np.where(ee > 1e-12, ((com - a) * e).sum(axis=1) / np.maximum(ee, 1e-12), 0.0)
        t = np.minimum(np.maximum(t, 0.0), 1.0)
        v = com - (a + t[:, None] * e)
        dist = np.sqrt((v * v).sum(axis=1) + EPS_LEN)
        rows = self._rowR[on]
        coef[rows] = w[rows] * self.scale / dist
        tang = np.zeros((self.n_rows, 2))
        tang[rows, 0], tang[rows, 1] = -v[:, 1] / dist, v[:, 0] / dist
        tr = np.zeros(self.n_rows)
        tr[rows] = t
        te = tr[self.ent_row]
        k = self._ew - self._ea * (1.0 - te) - self._eb * te  # d v / d (entry's coordinate)
        uvals = np.where(self._eyaw, 0.0, k * tang.ravel()[self._eflat])
        return uvals, coef
