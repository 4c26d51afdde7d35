"""Level 1 keeps placed objects clear of what stands still: obstacles in the end state.

A fixed scene object (a wall, a shelf board, a bin or a cup, a table) is never in
the end space's variables, and neither is a movable object the plan never places
(not ``movable`` in the end state, not held: an untouched piece stays at its initial
pose, which level 2 keeps). Yet a placement that cuts into either is no end state
at all: without these rows level 1 returned such optima and only level 2 found
them unreachable. Which pairs count is decided once per structure from heights
alone (heights come from contact): every placed object against every standing
object whose vertical extent overlaps its own and that it does not rest on,
directly or through other objects (what it rests on it touches or stands above,
an untouched piece something is placed on included; a container it rests in keeps
it off its walls through the support rows, see
:data:`hybrid.lgp.level1.geometry.BIN_CLEARANCE`), and that it can reach at all:
the support rows bound how far each placed object's centre can be from the
standing object its support chain starts on (:func:`reach`), so a pair farther
apart than that, plus both extents and the clearance, is left out (the pieces
waiting on the tower scenes' side table, out of reach of the target table, add no
row). A container is its outer envelope here
(:attr:`~hybrid.lgp.level1.geometry.Body.outer`).

Per pair the row is ``s (h_a(n) + clearance - sd(p_a)) <= 0``: ``sd`` the exact
signed distance in xy from the object's centre to the obstacle's footprint (a
rectangle, or a disc for a round one), ``n`` the unit direction from the
footprint's nearest point to that centre, and ``h_a(n)`` the object's support
function along it (its radius, or ``hx|n.u| + hy|n.v|`` for a box). The line
through the nearest point with normal ``n`` separates the obstacle from
everything beyond it, so the row is sufficient for a gap of ``clearance``; it is
exact where a face is nearest (a box beside a wall), conservative at corners. As
in :class:`~hybrid.lgp.level1.blocks.SeparationBlock`, a box's ``|.|`` terms are
one row per sign pattern (4 rows), each smooth; ``sd`` itself is C^1 outside the
footprint.
"""

from __future__ import annotations

import math

import numpy as np

from hybrid.komo.nlp import INEQ
from hybrid.lgp.level1.blocks import Block, SupportBlock
from hybrid.lgp.level1.geometry import BIN_CLEARANCE, BOX, Body
from hybrid.lgp.level1.space import EndSpace
from hybrid.lgp.level1.stable import support_pairs

#: m: the gap level 1 leaves between a placed object and a fixed one, the same as
#: inside a container: level 2's place keeps the path's collision margin from it
OBSTACLE_CLEARANCE = BIN_CLEARANCE
_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])


def _envelope(b: Body) -> tuple[float, float, float, float]:
    """(hx, hy, z low, z high) of a standing body as an obstacle (a container's outer)."""
    if b.outer is not None:
        hx, hy, h = b.outer
        zc = b.position[2] + b.centre_dz
    else:
        hx, hy, h, zc = b.hx, b.hy, b.height, b.position[2]
    return hx, hy, zc - 0.5 * h, zc + 0.5 * h


def standing(space: EndSpace) -> list[Body]:
    """The scene's bodies that stay where they are in this end state: the fixed ones
    and the movable ones the structure neither places (``movable``) nor holds, in
    the geometry's order."""
    geometry = space.geometry
    if geometry is None:
        return []
    free = set(space.variables) | set(space.ignored) | ({space.held} if space.held else set())
    return [b for name, b in geometry.items() if b.fixed or name not in free]


#: m: slack on :func:`reach`'s bound before a pair is left out (it is exact only at
#: feasible points; the solver's tolerance and the clearance's own slack fit in it)
REACH_SLACK = 0.05


def reach(space: EndSpace) -> tuple[np.ndarray, np.ndarray]:
    """(anchor (N, 2), radius (N,)): every object's centre stays within ``radius`` of
    ``anchor`` at any point the support rows allow, the anchor being the centre of
    the standing object its chain of first supporters starts on. Why this bound: per
    support the inner's centre is within ``|H - E|`` of the outer's per axis of the
    outer's frame, and ``|H - E| <= max(H, E)``, ``E`` at most the inner's half
    diagonal, whichever of the two is placed."""
    P = space.P0[:, :2].copy()
    rad = [0.0] * space.n
    hx, hy = space.half[:, 0].tolist(), space.half[:, 1].tolist()
    inner, outer = support_pairs(space)
    child = space.edges[0].tolist()
    placed = space.placed.tolist()
    src = list(range(space.n))  # the standing object each centre is bounded from
    seen: set[int] = set()
    # (on Python floats: a few scalar operations per placed object; supporters come first)
    for c, i, o in zip(child, inner.tolist(), outer.tolist()):
        if c in seen or not placed[c]:
            continue
        seen.add(c)
        s = o if i == c else i
        e = math.hypot(hx[i], hy[i])
        src[c] = src[s]
        rad[c] = rad[s] + math.hypot(max(hx[o], e), max(hy[o], e))
    return P[src], np.array(rad)


def _footprint_distance(p: np.ndarray, env: np.ndarray, bodies: list[Body]) -> np.ndarray:
    """(k,) xy distance from each point ``p[k]`` to the standing body ``bodies[k]``'s
    footprint (its envelope's half extents ``env[k, :2]``, turned by its yaw; a disc
    for a round one)."""
    c = np.array([b.position[:2] for b in bodies], float).reshape(-1, 2)
    yo = np.array([b.yaw for b in bodies], float)
    d = p - c
    co, si = np.cos(yo), np.sin(yo)
    q = np.abs(np.c_[d[:, 0] * co + d[:, 1] * si, d[:, 1] * co - d[:, 0] * si]) - env[:, :2]
    box = np.hypot(*np.maximum(q, 0.0).T)
    disc = np.maximum(np.hypot(d[:, 0], d[:, 1]) - env[:, 0], 0.0)
    return np.where(np.array([b.code != BOX for b in bodies], bool), disc, box)


def obstacle_pairs(space: EndSpace, tol: float = 1e-4,
                   clearance: float = OBSTACLE_CLEARANCE) -> tuple[np.ndarray, list[Body], np.ndarray]:
    """(placed object indices, the standing bodies, their envelopes (m, 4)) of every pair
    that must stay apart: vertical extents overlapping by more than ``tol``, the
    object not resting on the standing one, directly or through others, and within
    :func:`reach`. Empty without the scene's geometry."""
    none: tuple[np.ndarray, list[Body], np.ndarray] = (np.zeros(0, np.int64), [], np.zeros((0, 4)))
    if space.geometry is None or not space.placed.any():
        return none
    still = standing(space)
    if not still:
        return none
    env = np.array([_envelope(b) for b in still], float).reshape(-1, 4)
    placed = np.flatnonzero(space.placed)
    lo = space.P0[placed, 2] - 0.5 * space.height[placed]
    hi = space.P0[placed, 2] + 0.5 * space.height[placed]
    ok = (np.minimum(hi[:, None], env[None, :, 3]) - np.maximum(lo[:, None], env[None, :, 2])) > tol
    # what an object rests on, directly or through others (a block on a block in a bin), it
    # is above or inside: names come supporters first, so one pass collects them
    below: dict[str, set[str]] = {}
    for x in space.names:
        below[x] = set().union(*[{s} | below.get(s, set()) for s in space.supports.get(x, ())])
    column = {b.name: j for j, b in enumerate(still)}
    for k, i in enumerate(placed.tolist()):
        for s in below[space.names[i]] & column.keys():
            ok[k, column[s]] = False
    ia, jf = np.nonzero(ok)
    if ia.size:  # the pairs that overlap in height: those within reach
        anchor, rad = reach(space)
        obj = placed[ia]
        half = space.footprint()[obj]
        gap = _footprint_distance(anchor[obj], env[jf], [still[j] for j in jf.tolist()])
        near = gap <= rad[obj] + np.hypot(half[:, 0], half[:, 1]) + clearance + REACH_SLACK
        ia, jf = ia[near], jf[near]
    return placed[ia].astype(np.int64), [still[j] for j in jf.tolist()], env[jf]


class ObstacleBlock(Block):
    """The rows of the module docstring for pairs (object ``a[k]``, standing ``bodies[k]``)."""

    def __init__(self, a: np.ndarray, bodies: list[Body], env: np.ndarray, space: EndSpace,
                 clearance: float = OBSTACLE_CLEARANCE, scale: float = 10.0):
        m = a.size
        self.scale = scale
        box = space.code[a] == BOX
        count = np.where(box, 4, 1)
        self.pair = pair = np.repeat(np.arange(m), count)
        within = np.arange(pair.size) - np.repeat(np.cumsum(count) - count, count)
        sg = np.where(box[pair, None], _SIGNS[within % 4], 0.0)
        half = space.footprint()[a]
        self.su = half[pair, 0] * sg[:, 0]  # signed coefficients of n.u, n.v
        self.sv = half[pair, 1] * sg[:, 1]
        self.rad = (np.where(box, 0.0, half[:, 0]) + clearance)[pair]
        self.obj = a[pair]
        self.c = np.array([b.position[:2] for b in bodies], float).reshape(m, 2)[pair]
        yo = np.array([b.yaw for b in bodies], float)[pair]
        self.cu = np.c_[np.cos(yo), np.sin(yo)]  # the obstacle's axes in xy
        self.cv = np.c_[-np.sin(yo), np.cos(yo)]
        self.H = env[pair, :2]
        self.round = np.array([b.code != BOX for b in bodies], bool)[pair]
        k = pair.size
        super().__init__("obstacles", k, INEQ, np.repeat(np.arange(k), 3), np.repeat(self.obj, 3),
                         np.tile(SupportBlock._COORDS[[0, 1, 4]], k))

    def evaluate(self, P: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = P[self.obj, :2] - self.c
        # the rectangle: local coordinates, distance past each face, nearest-point direction
        dl = np.c_[np.einsum("ki,ki->k", d, self.cu), np.einsum("ki,ki->k", d, self.cv)]
        q = np.abs(dl) - self.H
        sgn = np.where(dl >= 0, 1.0, -1.0)
        m = np.maximum(q, 0.0)
        out = np.hypot(m[:, 0], m[:, 1])
        corner = (q > 0).all(axis=1)
        inside = out <= 0
        ax = np.argmax(q, axis=1)  # the face that is nearest (inside) or the only one past (a face region)
        nl = np.zeros_like(dl)
        nl[np.arange(len(ax)), ax] = sgn[np.arange(len(ax)), ax]
        nl = np.where(corner[:, None], sgn * m / np.where(corner, out, 1.0)[:, None], nl)
        sd = np.where(inside, q.max(axis=1), out)
        rho = np.where(corner, out, np.inf)  # dn/dp = (I - n n^T) / rho (0 on a face or inside)
        n = nl[:, :1] * self.cu + nl[:, 1:] * self.cv
        if self.round.any():  # a disc: n along the centre line, sd = |d| - r
            r = self.round
            L = np.sqrt((d[r] ** 2).sum(axis=1) + 1e-18)
            n[r] = d[r] / L[:, None]
            sd[r] = L - self.H[r, 0]
            rho[r] = L
        y = yaw[self.obj]
        c, s = np.cos(y), np.sin(y)
        u = np.c_[c, s]
        v = np.c_[-s, c]
        nu = (n * u).sum(axis=1)
        nv = (n * v).sum(axis=1)
        h = self.su * nu + self.sv * nv + self.rad
        G = self.su[:, None] * u + self.sv[:, None] * v  # dh/dn
        gn = (G * n).sum(axis=1)
        dh = (G - gn[:, None] * n) / rho[:, None]
        J = np.empty((self.pair.size, 3))
        J[:, :2] = dh - n
        J[:, 2] = self.su * nv - self.sv * nu
        return self.scale * (h - sd), (self.scale * J).ravel()


def obstacle_blocks(space: EndSpace, clearance: float = OBSTACLE_CLEARANCE, scale: float = 10.0) -> list[Block]:
    """The obstacle rows of ``space`` as one block (none when no pair can meet)."""
    a, bodies, env = obstacle_pairs(space, clearance=clearance)
    return [ObstacleBlock(a, bodies, env, space, clearance, scale)] if a.size else []
