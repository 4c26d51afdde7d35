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

import numpy as np

from hybrid.komo.nlp import INEQ
from hybrid.objectives.geometry import BOX
from hybrid.objectives.terms import EPS_LEN, Block

DISC, RECT, CAPSULE = 0, 1, 2


def _exclusive_subtree(space, y: int) -> list[int]:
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


class StabilityBlock(Block):
    def __init__(self, space, scale: float = 10.0, margin: float = 0.005):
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
            grp = _exclusive_subtree(space, y)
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
        self.G = len(kind)
        self.W = np.array(W).reshape(self.G, N)
        self.kind = np.array(kind, np.int64)
        self.reg = np.array(reg, np.int64).reshape(self.G, 2)
        self.rho = np.maximum(np.array(rho, float), 1e-4)
        self.hx = np.maximum(np.array(hx, float), 1e-4)
        self.hy = np.maximum(np.array(hy, float), 1e-4)
        self.scale = scale
        # rows: one per disc/capsule group, four per rectangle group
        nrow = np.where(self.kind == RECT, 4, 1)
        self.row_group = np.repeat(np.arange(self.G), nrow)
        self.row_sub = np.concatenate([np.arange(k) for k in nrow]) if self.G else np.zeros(0, np.int64)
        R = self.row_group.size
        # entries: every object with weight in the row's group or moving its region, x and y;
        # plus the region object's yaw for rectangles
        er, eo, ec = [], [], []
        for r in range(R):
            g = self.row_group[r]
            objs = sorted(set(np.flatnonzero(self.W[g]).tolist()) | set(self.reg[g].tolist()))
            for o in objs:
                er += [r, r]
                eo += [o, o]
                ec += [0, 1]
            if self.kind[g] == RECT:
                er.append(r), eo.append(int(self.reg[g, 0])), ec.append(2)
        super().__init__("stability", R, INEQ, np.array(er, np.int64), np.array(eo, np.int64),
                         np.array(ec, np.int64))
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

    def evaluate(self, P: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = self.row_group.size
        if R == 0:
            return np.zeros(0), np.zeros(0)
        com = self.W @ P[:, :2]  # (G, 2)
        a = P[self.reg[:, 0], :2]
        b = P[self.reg[:, 1], :2]
        phi_g = np.zeros(self.G)
        dcom = np.zeros((self.G, 2))  # d phi / d com (per group, disc & capsule)
        da = np.zeros((self.G, 2))
        db = np.zeros((self.G, 2))
        # discs and capsules: distance to the segment a-b (a == b for a disc)
        e = b - a
        ee = np.einsum("ij,ij->i", e, e)
        t = np.where(ee > 1e-12, np.einsum("ij,ij->i", com - a, e) / np.maximum(ee, 1e-12), 0.0)
        t = np.clip(t, 0.0, 1.0)
        q = a + t[:, None] * e
        v = com - q
        dist = np.sqrt(np.einsum("ij,ij->i", v, v) + EPS_LEN)
        n = v / dist[:, None]
        round_ = self.kind != RECT
        phi_g[round_] = (dist - self.rho)[round_]
        dcom[round_] = n[round_]
        da[round_] = (-(1.0 - t)[:, None] * n)[round_]  # envelope theorem: t is optimal
        db[round_] = (-t[:, None] * n)[round_]
        # per row: d phi / d com (RC), / d region object a (RA) and b (RB), / d yaw (RY)
        g = self.row_group
        phi = phi_g[g].copy()
        gr = round_[g]
        RC = dcom[g]
        RA = da[g]
        RB = db[g]
        RY = np.zeros(R)
        rect = ~gr
        if rect.any():
            gg = g[rect]
            c = self.reg[gg, 0]
            th = yaw[c]
            cs, sn = np.cos(th), np.sin(th)
            u = np.stack([cs, sn], axis=1)
            w = np.stack([-sn, cs], axis=1)
            sub = self.row_sub[rect]
            axis = np.where(sub[:, None] < 2, u, w)  # rows 0,1: +-u; rows 2,3: +-w
            dax = np.where(sub[:, None] < 2, w, -u)  # d axis / d theta
            sgn = np.where(sub % 2 == 0, 1.0, -1.0)
            half = np.where(sub < 2, self.hx[gg], self.hy[gg])
            d = com[gg] - P[c, :2]
            phi[rect] = sgn * np.einsum("ij,ij->i", axis, d) - half
            gcom = sgn[:, None] * axis
            RC[rect] = gcom
            RA[rect] = -gcom
            RB[rect] = 0.0
            RY[rect] = sgn * np.einsum("ij,ij->i", dax, d)
        r, cc = self.ent_row, self._ec
        vals = self._ew * RC[r, cc] + self._ea * RA[r, cc] + self._eb * RB[r, cc]
        vals = np.where(self._eyaw, RY[r], vals)
        return self.scale * phi, self.scale * vals
