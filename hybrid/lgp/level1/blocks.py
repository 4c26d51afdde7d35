"""Vectorized psi terms over an :class:`~hybrid.lgp.level1.space.EndSpace`.

Each block holds the index arrays of all its terms, built once per structure;
``evaluate(P, yaw)`` returns the block's residuals and the values of its
Jacobian entries in a fixed order, with no Python loop over terms. The
entries' (row, object, coordinate) triples are fixed too, so the assembled
NLP maps them to CSR storage once (:class:`hybrid.lgp.level1.psi.PsiNLP`).

Coordinates are 0 = x, 1 = y, 2 = yaw (z never varies: heights come from contact).
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import chain
from typing import ClassVar

import numpy as np

from hybrid.komo.nlp import INEQ, SOS

EPS_ABS = 1e-3  # smoothing of |t| as sqrt(t^2 + eps^2): keeps box extents C^1 in yaw
EPS_LEN = 1e-9


@dataclass
class Block:
    """Common layout: ``n_rows`` rows of one type, entries (row, obj, coord)."""

    name: str
    n_rows: int
    row_type: int
    ent_row: np.ndarray  # local row of each Jacobian entry
    ent_obj: np.ndarray  # object index of each entry
    ent_coord: np.ndarray  # coordinate (0 x, 1 y, 2 yaw) of each entry

    #: Optional abilities, declared per class (the defaults below say "not offered"):
    #: ``curvature(P, yaw, w)`` for the SQP's Lagrangian Hessian, ``untangle(P, movable)``
    #: for starts whose objects coincide. A subclass that overrides one sets its flag.
    has_curvature: ClassVar[bool] = False
    can_untangle: ClassVar[bool] = False

    def evaluate(self, P: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def curvature(self, P: np.ndarray, yaw: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u per entry, c per row) with ``sum_r c_r u_r u_r^T`` a PSD approximation of
        ``sum_r w_r Hess(phi_r)`` (see :meth:`hybrid.lgp.level1.psi.PsiNLP.curvature`)."""
        raise NotImplementedError(f"block '{self.name}' offers no curvature")

    def untangle(self, P: np.ndarray, movable: np.ndarray) -> np.ndarray:
        """``P`` with coincident objects pushed apart (a copy; only blocks that can)."""
        return P


class SupportBlock(Block):
    """Per support pair: the inner object's centre within the outer's area shrunk
    by the inner's extent, per axis of the outer's frame: 4 rows
    ``s*(+-r_a - R_a) <= 0`` with ``R_a = |H_a - E_a|`` (the author's |d1 - d2|).

    ``inner`` is the object with the smaller footprint (the post under a board,
    the board on the table), ``outer`` the other; ``E`` is the inner's half
    extent along the outer's axes: its radius, or for a box
    ``hx|cos t| + hy|sin t|`` and ``hx|sin t| + hy|cos t|`` with t the relative
    yaw, so yaw matters for boards. A round outer object uses world axes (a
    square approximation of its disc, as the 2015 code does).

    ``contain`` (per pair) marks an outer that is a container's floor: there
    ``R = H - E`` without the ``|.|``, so the inner must fit (the author's
    ``|d1 - d2|`` lets an object wider than the floor, or turned the wrong way in
    it, hang over the walls by ``E - H``).
    """

    # d(rx, ry)/d(xi, yi, xo, yo) = c * CC + s * CS
    CC = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0]])
    CS = np.array([[0.0, 1.0, 0.0, -1.0], [-1.0, 0.0, 1.0, 0.0]])
    SEL = np.array([0, 0, 1, 1])  # row r of a pair uses axis SEL[r] with sign SGN[r]
    SGN = np.array([1.0, -1.0, 1.0, -1.0])

    has_curvature = True

    def __init__(self, inner: np.ndarray, outer: np.ndarray, space, scale: float = 10.0,
                 contain: np.ndarray | None = None):
        m = inner.size
        self.contain = np.zeros(m, bool) if contain is None else np.asarray(contain, bool)
        self.inner, self.outer, self.scale, self.m = inner, outer, scale, m
        H = space.half[outer]
        hi = space.half[inner]
        ib = (space.code[inner] == 0).astype(float)
        ob = (space.code[outer] == 0).astype(float)
        self.ob = ob
        self.any_box = bool(ib.any())
        self.ti, self.to = ib, -ib * ob  # t = ti*yaw_i + to*yaw_o (relative yaw of a box inner)
        self.hxb, self.hyb = hi[:, 0] * ib, hi[:, 1] * ib
        self.Hc = H - hi * (1.0 - ib)[:, None]  # H - E for round inners (constant part)
        self.Rc = np.where(self.contain[:, None], self.Hc, np.abs(self.Hc))  # R when no inner is a box
        self.Rrow = self.Rc[:, self.SEL]
        self.yaw_objs = np.column_stack([inner, outer])
        self.turns = ((space.col[outer, 2] >= 0) & (ob > 0) & (ib == 0)).astype(float)  # see curvature()
        self._turning = np.flatnonzero(self.turns > 0.0)
        # entries: each of a pair's 4 rows on (inner x, y, outer x, y, inner yaw, outer yaw)
        objs = np.empty((m, 4, 6), np.int64)
        objs[:, :, [0, 1, 4]] = inner[:, None, None]
        objs[:, :, [2, 3, 5]] = outer[:, None, None]
        super().__init__(
            "support", 4 * m, INEQ, np.repeat(np.arange(4 * m), 6), objs.ravel(),
            np.tile(self._COORDS, 4 * m),
        )

    _COORDS = np.array([0, 1, 0, 1, 2, 2])

    # per row (4) x entry (6) patterns: J = k (c CC4 + s CS4 + ob*ry CRY + ob*rx CRX) + yaw part
    CC4 = SGN[:, None] * np.concatenate([CC[SEL], np.zeros((4, 2))], axis=1)
    CS4 = SGN[:, None] * np.concatenate([CS[SEL], np.zeros((4, 2))], axis=1)
    CRY = np.zeros((4, 6))
    CRY[0, 5], CRY[1, 5] = 1.0, -1.0
    CRX = np.zeros((4, 6))
    CRX[2, 5], CRX[3, 5] = -1.0, 1.0
    PAT = np.stack([CC4.ravel(), CS4.ravel(), CRY.ravel(), CRX.ravel()])  # (4, 24)

    def evaluate(self, P, yaw):
        i, o = self.inner, self.outer
        yo = yaw[o] * self.ob
        c, s = np.cos(yo), np.sin(yo)
        d = P[i, :2] - P[o, :2]
        rx = c * d[:, 0] + s * d[:, 1]
        ry = c * d[:, 1] - s * d[:, 0]
        k = self.scale
        coef = np.empty((self.m, 4))  # (filled in place: np.column_stack costs as much as the rest)
        coef[:, 0], coef[:, 1] = c, s
        np.multiply(self.ob, ry, out=coef[:, 2])
        np.multiply(self.ob, rx, out=coef[:, 3])
        J = (coef @ self.PAT).reshape(self.m, 4, 6)  # one matmul instead of 4 outer products
        if not self.any_box:
            phi = np.empty((self.m, 4))  # (in place, as coef: half of column_stack's cost)
            phi[:, 0], phi[:, 2] = rx, ry
            np.negative(rx, out=phi[:, 1])
            np.negative(ry, out=phi[:, 3])
            phi -= self.Rrow
            return (k * phi).ravel(), (k * J).ravel()
        phi = np.empty((self.m, 4))
        D = self.Hc.copy()  # H - E
        dE = np.zeros((self.m, 2))  # dE/dt
        t = self.ti * yaw[i] + self.to * yaw[o]
        ct, st = np.cos(t), np.sin(t)
        ac = np.sqrt(ct * ct + EPS_ABS * EPS_ABS)
        as_ = np.sqrt(st * st + EPS_ABS * EPS_ABS)
        D[:, 0] -= self.hxb * ac + self.hyb * as_
        D[:, 1] -= self.hxb * as_ + self.hyb * ac
        u = -ct * st / ac  # d|cos t|/dt
        v = st * ct / as_  # d|sin t|/dt
        dE[:, 0] = self.hxb * u + self.hyb * v
        dE[:, 1] = self.hxb * v + self.hyb * u
        sg = np.where((D >= 0.0) | self.contain[:, None], 1.0, -1.0)
        R = sg * D
        dR = (sg * dE)[:, self.SEL]  # d(-R)/dt per row
        phi[:, 0] = rx - R[:, 0]
        phi[:, 1] = -rx - R[:, 0]
        phi[:, 2] = ry - R[:, 1]
        phi[:, 3] = -ry - R[:, 1]
        J[:, :, 4] += dR * self.ti[:, None]
        J[:, :, 5] += dR * self.to[:, None]
        return (k * phi).ravel(), (k * J).ravel()


    def curvature(self, P: np.ndarray, yaw: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The PSD part of the rows' Hessians for the SQP (see
        :meth:`hybrid.lgp.level1.psi.PsiNLP.curvature`), for a round inner on a box
        outer whose yaw is a variable: its offset is rotated into the outer's frame,
        so a row ``sgn r_a - R`` is bilinear in the outer's yaw and the offset
        ``d = p_i - p_o``. In the plane of (yaw, (b, -b)/sqrt 2) with
        ``b = d^2 r_a / d yaw d d`` (a unit vector) its Hessian is
        ``sgn [[-r_a, sqrt 2], [sqrt 2, 0]]`` and zero elsewhere; the positive
        eigenpair is the term. Why: steps that turn a board over its posts were
        the most rejected ones once the stability rows had their curvature. Box
        inners (whose extent terms have kinks in the relative yaw) get none."""
        uvals, coef = np.zeros(self.ent_row.size), np.zeros(self.n_rows)
        wr = w.reshape(self.m, 4)
        p = self._turning[(wr[self._turning] > 0.0).any(axis=1)]  # only these pairs
        if not p.size:
            return uvals, coef
        # (the plain formulas' operations, on the turning pairs with weight only, constants
        # folded, no column_stack or flat-index scatter: the same numbers, measured 56 -> 37
        # us per call at 30 objects; tests/objectives/test_curvature.py holds the formulas)
        i, o = self.inner[p], self.outer[p]
        c, s = np.cos(yaw[o]), np.sin(yaw[o])
        d = P[i, :2] - P[o, :2]
        rx = c * d[:, 0] + s * d[:, 1]
        ry = c * d[:, 1] - s * d[:, 0]
        alpha = np.empty((p.size, 4))  # -SGN * (rx, rx, ry, ry)
        np.negative(rx, out=alpha[:, 0])
        alpha[:, 1] = rx
        np.negative(ry, out=alpha[:, 2])
        alpha[:, 3] = ry
        lam = 0.5 * (alpha + np.sqrt(alpha * alpha + self._B4))  # the positive eigenvalue
        ub = lam - alpha  # its eigenvector's offset component (the yaw one is beta)
        nrm = np.sqrt(self._BB + ub * ub)
        ut, ub = self._BETA / nrm, ub / (nrm * np.sqrt(2.0))
        U = uvals.reshape(self.m, 4, 6)[p]  # entries: inner x, y, outer x, y, inner yaw, outer yaw
        bx = np.empty((p.size, 4))  # (-s, -s, -c, -c)
        np.negative(s, out=bx[:, 0])
        bx[:, 1] = bx[:, 0]
        np.negative(c, out=bx[:, 2])
        bx[:, 3] = bx[:, 2]
        by = np.empty((p.size, 4))  # (c, c, -s, -s)
        by[:, 0] = by[:, 1] = c
        by[:, 2] = by[:, 3] = bx[:, 0]
        np.multiply(ub, bx, out=U[:, :, 0])
        np.multiply(ub, by, out=U[:, :, 1])
        np.negative(U[:, :, 0], out=U[:, :, 2])
        np.negative(U[:, :, 1], out=U[:, :, 3])
        U[:, :, 5] = ut
        uvals.reshape(self.m, 4, 6)[p] = U
        coef.reshape(self.m, 4)[p] = np.maximum(wr[p], 0.0) * self.scale * lam
        return uvals, coef

    # curvature()'s constants: beta = sqrt(2) SGN, and beta^2, 4 beta^2 as its formulas form them
    _BETA = np.sqrt(2.0) * SGN
    _BB = _BETA * _BETA
    _B4 = 4.0 * _BETA * _BETA


class SpreadBlock(Block):
    """Per group member j: ``w (1 - d_j)``, d_j the 3D distance of j to the group's
    centroid (the supporters of one object, or the objects on one object):
    maximizing the spread of a support polygon."""

    def __init__(self, groups: Sequence[Sequence[int]], weights: np.ndarray, space):
        sizes = np.array([len(g) for g in groups], np.int64)
        self.members = np.fromiter(chain.from_iterable(groups), np.int64, int(sizes.sum()))
        self.gid = np.repeat(np.arange(len(groups)), sizes)
        self.w = np.repeat(np.asarray(weights, float), sizes)
        self.inv_n = np.repeat(1.0 / sizes, sizes)
        self.n_groups = len(groups)
        self.starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self.inv_size = (1.0 / sizes)[:, None]
        # entries: for row (g, j), every member k of g (ascending), coords x then y;
        # built as arrays: row r repeated |g| times, k running over g's members
        T = self.members.size
        per_row = sizes[self.gid]  # |g| for each row
        rows = np.repeat(np.arange(T), per_row)
        first = np.repeat(self.starts[self.gid], per_row)  # the row's group's first member
        run = np.arange(rows.size) - np.repeat(np.cumsum(per_row) - per_row, per_row)
        self.e_row = np.repeat(rows, 2)
        self.e_k = np.repeat(first + run, 2)  # member position (in self.members) of the entry's object
        self.e_c = np.tile(np.array([0, 1], np.int64), rows.size)
        self.coef = (self.e_row == self.e_k).astype(float) - self.inv_n[self.e_row]
        super().__init__("spread", self.members.size, SOS, self.e_row, self.members[self.e_k], self.e_c)

    def evaluate(self, P, yaw):
        Pm = P[self.members]
        cen = np.add.reduceat(Pm, self.starts, axis=0) * self.inv_size  # members are grouped
        v = Pm - cen[self.gid]
        d = np.sqrt((v * v).sum(axis=1) + EPS_LEN)
        phi = self.w * (1.0 - d)
        nrm = v / d[:, None]
        jac = -self.w[self.e_row] * nrm[self.e_row, self.e_c] * self.coef
        return phi, jac


class OffsetBlock(Block):
    """Per anchor a with group G: 3 rows ``w (p_a - mean_G p)`` (the 3D offset of an
    object from its supporters' centroid, or of the objects above it). Linear in
    x, so its Jacobian is constant; the z row is a constant of the structure."""

    def __init__(self, anchors: np.ndarray, groups: Sequence[Sequence[int]], weights: np.ndarray, space):
        self.anchors = anchors
        self.w = np.asarray(weights, float)
        na = anchors.size
        sizes = np.array([len(g) for g in groups], np.int64)
        members = np.fromiter(chain.from_iterable(groups), np.int64, int(sizes.sum()))
        A = np.zeros((na, space.n))
        A[np.arange(na), anchors] += 1.0
        # the same additions, in the same order per cell, as one np.add.at per anchor
        np.add.at(A, (np.repeat(np.arange(na), sizes), members), np.repeat(-1.0 / sizes, sizes))
        self.A = self.w[:, None] * A  # (na, N): residual = A @ P
        # entries per anchor a: rows 3a (x) then 3a + 1 (y), each over the objects with a
        # nonzero coefficient (ascending): the nonzeros of a (na, 2, N) mask in C order
        nz = np.broadcast_to((self.A != 0.0)[:, None, :], (na, 2, space.n))
        ea, ec, eo = np.nonzero(nz)
        self.vals = self.A[ea, eo].astype(float)
        super().__init__("center", 3 * na, SOS, (3 * ea + ec).astype(np.int64), eo.astype(np.int64),
                         ec.astype(np.int64))

    def evaluate(self, P, yaw):
        return (self.A @ P).ravel(), self.vals


# sign patterns (su_a, sv_a, su_b, sv_b) of a separation pair's rows, keyed by (a is a
# box, b is a box); a disc has no |.| terms (signs 0): 16, 4, 4 and 1 rows
_SIGNS = np.array([[a, b, c, d] for a in (1, -1) for b in (1, -1)
                   for c in (1, -1) for d in (1, -1)], float)
_SEPARATION_PATTERNS = {(ia, ib): np.unique(_SIGNS * np.array([ia, ia, ib, ib], float), axis=0)
                        for ia in (0, 1) for ib in (0, 1)}
_PATTERN_TABLE = np.zeros((4, 16, 4))  # [2 ia + ib, p]: the p-th pattern (zero rows after the last)
for (_ia, _ib), _pat in _SEPARATION_PATTERNS.items():
    _PATTERN_TABLE[2 * _ia + _ib, :len(_pat)] = _pat


class SeparationBlock(Block):
    """Non-penetration of two objects at overlapping heights:
    ``s (h_a(n) + h_b(n) - |p_b - p_a|) <= 0`` with n the unit vector between
    their centres and h the footprint's support function along n (r for a
    disc, ``hx|n.u| + hy|n.v|`` for a box with axes u, v).

    The centre line is one candidate separating axis, so this is sufficient for
    non-overlap: exact for two discs, conservative for boxes (two boards offset
    diagonally are kept a little farther apart than needed).

    Why one row per sign pattern: ``|n.u|`` has a kink where n is along a box
    axis (two boards side by side, the common case), and a smoothed ``|.|``
    there makes every Gauss-Newton or SQP model wrong at first order for steps
    longer than the smoothing width (measured: trust regions collapsing to
    1e-4 m). ``hx|a| + hy|b| = max over signs of hx(+-a) + hy(+-b)``, so the
    constraint is the same set as the rows ``s (sum of signed terms - |d|) <= 0``
    for every sign pattern of the boxes' terms (4 per box: 16 rows for two
    boards, 4 for a board and a disc, 1 for two discs), each smooth. Only the
    pattern matching the true signs can be active; the others lie
    ``2 hx|n.u|``-ish below it and cost nothing in a solver that only sees
    active or nearly active rows.
    """

    can_untangle = True

    def __init__(self, a: np.ndarray, b: np.ndarray, space, scale: float = 10.0):
        self.a, self.b, self.scale = a, b, scale
        m = a.size
        self.m = m
        self.ab = np.concatenate([a, b])
        half = space.half[self.ab]
        box = (space.code[self.ab] == 0)
        self.r = half[:, 0] * (~box)
        self.any_box = bool(box.any())
        self.rsum = self.r[:m] + self.r[m:]
        # pieces: pair q(p) and the signs of its box terms (0 for a disc: no term), the
        # p-th piece of a pair taking row p of its kind's pattern table
        na, nb = box[:m].astype(int), box[m:].astype(int)
        count = 4 ** (na + nb)
        self.pair = np.repeat(np.arange(m), count)
        within = np.arange(self.pair.size) - np.repeat(np.cumsum(count) - count, count)
        sg = _PATTERN_TABLE[(2 * na + nb)[self.pair], within]
        self.hu_a = half[:m, 0][self.pair] * sg[:, 0]  # signed coefficients of n.u, n.v
        self.hv_a = half[:m, 1][self.pair] * sg[:, 1]
        self.hu_b = half[m:, 0][self.pair] * sg[:, 2]
        self.hv_b = half[m:, 1][self.pair] * sg[:, 3]
        self.rs_p = self.rsum[self.pair]
        k = self.pair.size
        self.k = k
        objs = np.empty((m, 6), np.int64)  # entries per row: a x, y, b x, y, a yaw, b yaw
        objs[:, [0, 1, 4]] = a[:, None]
        objs[:, [2, 3, 5]] = b[:, None]
        super().__init__("separation", k, INEQ, np.repeat(np.arange(k), 6), objs[self.pair].ravel(),
                         np.tile(SupportBlock._COORDS, k))

    def evaluate(self, P, yaw):
        m, q = self.m, self.pair
        d = P[self.b, :2] - P[self.a, :2]
        d0, d1 = d[:, 0], d[:, 1]
        L = np.sqrt((d0 * d0 + d1 * d1) + EPS_LEN)  # (einsum's per-call cost was ~15 us here)
        n = d / L[:, None]
        if not self.any_box:  # discs only: one row per pair, h = r, no yaw
            J = np.zeros((m, 6))
            J[:, 0:2] = n
            J[:, 2:4] = -n
            return self.scale * (self.rsum - L), (self.scale * J).ravel()
        y = yaw[self.ab]
        c, s = np.cos(y), np.sin(y)
        n0 = np.concatenate([n[:, 0], n[:, 0]])
        n1 = np.concatenate([n[:, 1], n[:, 1]])
        nu = n0 * c + n1 * s  # n in each object's axes
        nv = n1 * c - n0 * s
        nua, nva, nub, nvb = nu[:m][q], nv[:m][q], nu[m:][q], nv[m:][q]
        ca, sa, cb, sb = c[:m][q], s[:m][q], c[m:][q], s[m:][q]
        Au, Av, Bu, Bv = self.hu_a, self.hv_a, self.hu_b, self.hv_b
        h = Au * nua + Av * nva + Bu * nub + Bv * nvb + self.rs_p
        # gradient of the signed support terms with respect to n (world frame)
        Gx = Au * ca - Av * sa + Bu * cb - Bv * sb
        Gy = Au * sa + Av * ca + Bu * sb + Bv * cb
        Lq, nx, ny = L[q], n[q, 0], n[q, 1]
        gn = Gx * nx + Gy * ny
        J = np.empty((self.k, 6))
        J[:, 2] = (Gx - gn * nx) / Lq - nx
        J[:, 3] = (Gy - gn * ny) / Lq - ny
        J[:, 0] = -J[:, 2]
        J[:, 1] = -J[:, 3]
        J[:, 4] = Au * nva - Av * nua
        J[:, 5] = Bu * nvb - Bv * nub
        J *= self.scale
        return self.scale * (h - Lq), J.ravel()

    def untangle(self, P: np.ndarray, movable: np.ndarray, min_dist: float = 5e-3,
                 step: float = 0.01) -> np.ndarray:
        """P with every pair whose centres (nearly) coincide pushed ``step`` apart.

        Why: at coincident centres the centre line, and with it every row's
        gradient, is undefined (|J| ~ 1/|d|), which wrecks any Gauss-Newton or
        SQP model there; starts put objects at their supporters' centroid, so
        two boards on coincident supports, or a start that ignored separations,
        do coincide. Directions follow the golden angle over the pair index, so
        the result is deterministic and no two nudges are parallel."""
        P = P.copy()
        if not self.m:
            return P
        # the pair-by-pair walk, visiting only the pairs that can act: those (nearly)
        # coincident at the start, and later pairs of an object once it has moved (its
        # distances changed); every other pair's test is the vectorized one, unchanged
        d = P[self.b, :2] - P[self.a, :2]
        todo = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) < min_dist).tolist()  # sorted: a heap
        if not todo:
            return P
        pairs_of: dict[int, list[int]] | None = None
        q = -1
        while todo:
            p = heapq.heappop(todo)
            if p <= q:  # queued twice
                continue
            q = p
            a, b = int(self.a[q]), int(self.b[q])
            if np.hypot(*(P[b, :2] - P[a, :2])) >= min_dist:
                continue
            moved = b if movable[b] else a if movable[a] else None
            if moved is None:
                continue
            ang = 2.399963229728653 * (q + 1)
            u = step * np.array([np.cos(ang), np.sin(ang)])
            if moved == b:
                P[b, :2] += u
            else:
                P[a, :2] -= u
            if pairs_of is None:
                pairs_of = {}
                for k, (i, j) in enumerate(zip(self.a.tolist(), self.b.tolist())):
                    pairs_of.setdefault(i, []).append(k)
                    pairs_of.setdefault(j, []).append(k)
            for k in pairs_of[moved]:
                if k > q:
                    heapq.heappush(todo, k)
        return P
