"""Level 3 per phase: one small KOMO problem between each pair of fixed keyframes.

Why per phase: the keyframes of level 2 already fix every kinematic switch (each
grasp and each place), and the robot rests there. Between two of them the path
is an independent problem: the transit to a grasp, or the carry to a place. One
problem over the whole path (what level 3 was) lets one bad segment sink every
other, and its solver stalls as the tower grows; per phase, each problem has
``steps`` slices (a few hundred variables), a failing phase is retried alone with
another initial path or a finer time grid, and the rest of the path is kept.

Initial paths. Interpolating two keyframes linearly in joint space sweeps the
held object sideways through the tower it is built on, and a local optimizer
started there rarely gets out (the failures of the old level 3: "b4 and c5
interpenetrate"). For a robot whose first joints are a planar base and a vertical
lift (the default robot), a collision-free initial path exists by construction:
lift straight up until every part of the robot and the held object is above
everything it could meet, move base and arm at that height, and come straight
down (:func:`lift_traverse_lower`). KOMO then smooths it under the same collision
constraints. Robots without a lift start from the linear interpolation.

Each phase ends at rest (zero velocity at every keyframe), so phases join with
continuous velocities, and the path can be time-parametrized per phase.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from hybrid.komo.collisions import Body, Collisions, Schedule
from hybrid.komo.features import JointState
from hybrid.komo.front import SolveOptions, solve
from hybrid.komo.kin import MANIP, Chain
from hybrid.komo.nlp import EQ, INEQ
from hybrid.komo.problem import KOMOProblem
from hybrid.komo.solver import SolverOptions
from hybrid.komo.world_features import FrameAxis, FrameHeight, FrameOrientation, FramePosition
from hybrid.motion.grasps import overhung
from hybrid.motion.manip import PickPlace, add_robot_terms, build_schedule

ORDER = 2  # accelerations
SWEEP_TOL = 2e-3  # m: allowed penetration between slices (the validator's tolerance)
TRAVERSE_CLEARANCE = 0.08  # m: lowest robot / held point above the highest object top when traversing
# m: the vertical lift / descent clears the tops of objects this close (footprint circles): a
# smoothed path leaves the vertical there, and between slices it cut through nearer posts
APPROACH_REACH = 0.3


@dataclass(frozen=True)
class PhaseSpec:
    """Phase ``index`` from keyframe ``a`` to keyframe ``b`` (transit or carry of ``op``)."""

    index: int
    op: int  # the manipulation it belongs to
    carry: bool  # True: the object of ``op`` is held throughout
    a: np.ndarray
    b: np.ndarray


@dataclass(frozen=True)
class PhaseResult:
    """One phase's solved slices (``steps`` rows, the last equal to keyframe b)."""

    index: int
    feasible: bool
    q: np.ndarray
    steps: int
    status: str
    attempts: tuple[str, ...]
    sos: float = 0.0
    max_eq: float = 0.0
    max_ineq: float = 0.0
    clearance: float = float("inf")  # smallest signed distance between slices (m)
    iterations: int = 0
    evaluations: int = 0
    holder: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # per slice, -1 none
    R: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3, 3)))  # resting poses per slice
    p: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    time_s: float = 0.0
    history: tuple[dict, ...] = ()  # the accepted solve's outer iterations


@dataclass(frozen=True)
class PhaseProblem:
    """A built phase problem and what interpreting its solution needs."""

    problem: KOMOProblem
    collisions: Collisions
    schedule: Schedule


def phase_schedule(bodies: list[Body], ops: Sequence[PickPlace], phase: int, steps: int) -> Schedule:
    """The manipulation schedule of one phase: rows of the whole skeleton's schedule
    (with ``steps`` slices per phase) for the phase's slices and its prefix."""
    M = len(ops)
    full = build_schedule(bodies, list(ops), 2 * M * steps, ORDER, steps)
    r0, r1 = phase * steps, phase * steps + steps + ORDER
    return Schedule(full.holder[r0:r1].copy(), full.R[r0:r1].copy(), full.p[r0:r1].copy(),
                    full.contact[r0:r1].copy(), ORDER,
                    None if full.touch is None else full.touch[r0:r1].copy(),
                    None if full.contact_floor is None else full.contact_floor[r0:r1].copy())


SIDE_RISE = 0.02  # m: a side-grasped object rises this much while it slides out along the approach


def _ramp_targets(p0: np.ndarray, lift: float | np.ndarray, J: int) -> np.ndarray:
    """J points from ``p0``: ``lift`` straight up (a number), or along the vector ``lift``."""
    j = np.arange(1, J + 1)
    if np.ndim(lift) == 0:
        return np.asarray(p0, float)[None] + np.outer(float(lift) * j / J, [0.0, 0.0, 1.0])
    return np.asarray(p0, float)[None] + np.outer(j / J, np.asarray(lift, float))


def slide_length(P: np.ndarray, R: np.ndarray, half: np.ndarray, rad: np.ndarray, o: int, p: np.ndarray,
                 a: np.ndarray, minimum: float, margin: float = 0.03, longest: float = 0.6) -> float:
    """How far to move object ``o`` at ``p`` back along the horizontal approach ``a``
    (out towards the hand) until no object that overhangs it within
    :data:`~hybrid.motion.grasps.HAND_ROOM` is over its footprint (+ ``margin``): a
    side grasp's ramp, which leaves from under a shelf board before anything rises."""
    from hybrid.motion.grasps import HAND_ROOM

    top_o = p[2] + half[o, 2]
    low = P[:, 2] - half[:, 2]
    over = (low >= top_o - 1e-6) & (low - top_o < HAND_ROOM) & (np.arange(len(P)) != o)
    s = np.linspace(minimum, longest, 24)
    if not over.any():
        return float(minimum)
    q = p[None, :2] - s[:, None] * np.asarray(a, float)[None, :2]  # (S, 2)
    rel = np.einsum("nji,snj->sni", R[over][:, :2, :2], q[:, None, :] - P[over][None, :, :2])
    gap = np.linalg.norm(np.maximum(np.abs(rel) - half[over][None, :, :2], 0.0), axis=2).min(axis=1)
    ok = np.flatnonzero(gap >= rad[o] + margin)
    return float(s[ok[0]] if ok.size else s[-1])


def approach_height(P: np.ndarray, R: np.ndarray, half: np.ndarray, rad: np.ndarray, o: int, p: np.ndarray,
               minimum: float, margin: float = 0.03, headroom: float = 0.01, reach: float = 0.1) -> float:
    """How high to lift object ``o`` at ``p`` so its underside clears every neighbour's top,
    but never into an object that overhangs ``o`` there.

    Neighbours are objects whose footprint circle comes within ``reach`` of ``o``'s
    (they could be swept through by a sideways move right after the lift).
    Fixed tables are below by construction and never count. An overhang is an
    object wholly above ``o`` whose footprint (its own rectangle, in its frame
    ``R``) comes within ``o``'s radius of ``p``: a post placed on a low board under
    a higher board of the tower. There no straight descent from above exists, so
    the lift stops ``headroom`` below the overhang and the motion before it comes
    in sideways. (Clearing every neighbour's top made that lift run through the
    board: 3.8 cm of violation in the path of tower-12-s0's 92.2 tower as found.)
    """
    bottom, top_o = p[2] - half[o, 2], p[2] + half[o, 2]
    d = np.linalg.norm(P[:, :2] - p[:2], axis=1) - rad - rad[o]
    top = P[:, 2] + half[:, 2]
    low = P[:, 2] - half[:, 2]
    others = np.arange(len(P)) != o
    # the offset of p in each object's frame, against its half extents
    rel = np.einsum("nji,nj->ni", R[:, :2, :2], p[:2] - P[:, :2])
    gap = np.linalg.norm(np.maximum(np.abs(rel) - half[:, :2], 0.0), axis=1)
    over = others & (low >= top_o - 1e-6) & (gap < rad[o])
    ceiling = float(low[over].min()) - top_o - headroom if over.any() else np.inf
    near = (d < reach) & (top > bottom + 1e-6) & others & ~over
    need = float((top[near] - bottom).max()) + margin if near.any() else 0.0
    return max(0.0, min(max(minimum, need), ceiling))


def build_phase(chain: Chain, bodies: list[Body], ops: Sequence[PickPlace], spec: PhaseSpec, steps: int,
                x_init: np.ndarray | None, margin: float, clearance: float, vertical: bool = True,
                control_scale: float = 1.0, home_scale: float = 0.05) -> PhaseProblem:
    """The KOMO problem of one phase: ``steps`` slices from rest at ``a`` to rest at ``b``."""
    n = chain.n
    mcols = chain.manip_columns()
    rcols = np.setdiff1d(np.arange(n), mcols)
    a, b = np.asarray(spec.a, float), np.asarray(spec.b, float)
    prefix = np.repeat(a[None], ORDER, axis=0)
    prefix[:, mcols] = b[mcols]  # the virtual frame is the next grasp's (nothing physical before it)
    P = KOMOProblem(T=steps, n=n, prefix=prefix, tau=1.0, kind="path")
    P.x_init = x_init
    allt = slice(None)
    add_robot_terms(P, chain, ORDER, control_scale, home_scale)
    P.add(JointState(mcols), allt, EQ, target=np.tile(b[mcols], (steps, 1)), name="manip-fixed")
    last = np.array([steps - 1])
    P.add(JointState(rcols), last, EQ, target=b[rcols][None], name="keyframe")
    P.add(JointState(rcols), last, EQ, order=1, name="rest")
    sched = phase_schedule(bodies, ops, spec.index, steps)
    J = max(2, steps // 4)
    if vertical and 2 * J + 2 < steps:
        names = {bd.name: i for i, bd in enumerate(bodies)}
        op = ops[spec.op]
        o = names[op.obj]
        half = np.array([bd.half for bd in bodies])
        rad = np.linalg.norm(half[:, :2], axis=1)
        k = ORDER
        Pr, Rr = sched.p[k], sched.R[k]  # resting poses at the phase's first slice
        Pl, Rl = sched.p[-1], sched.R[-1]  # ... and at its last
        times, pos, axes = [], [], []
        frame = MANIP if spec.carry else chain.gripper
        # the ramps follow each grasp's approach (hybrid.motion.grasps): a top grasp's are
        # vertical; a side grasp's hand comes in and leaves horizontally, the object it
        # holds slides out (rising SIDE_RISE) before it rises, and is lowered onto its
        # placement from above unless something overhangs that too
        ends: list[tuple[np.ndarray, float | np.ndarray, np.ndarray, np.ndarray]] = []  # p0, lift, t, hand z
        leave, arrive = np.arange(0, J), steps - 2 - np.arange(1, J + 1)
        down_z = np.array([0.0, 0.0, -1.0])

        def side(Pz: np.ndarray, Rz: np.ndarray, obj: int, p_obj: np.ndarray, ax: np.ndarray,
                 rise: float) -> np.ndarray:
            ln = slide_length(Pz, Rz, half, rad, obj, p_obj, ax, clearance)
            return -ax * ln + np.array([0.0, 0.0, rise])

        if spec.carry:  # lift from where it was grasped, descend onto the placement
            Rg, pg = Rr[o], Pr[o]
            pq, Rq = np.asarray(op.p, float), np.asarray(op.R, float)
            ax = op.grasp.approach(Rg)
            axq = Rq @ Rg.T @ ax  # the approach at the placement (the object moved with the hand)
            up: float | np.ndarray
            down: float | np.ndarray
            up = approach_height(Pr, Rr, half, rad, o, pg, clearance, reach=APPROACH_REACH) \
                if op.grasp.is_top else side(Pr, Rr, o, pg, ax, SIDE_RISE)
            Pq, Rqs = Pl.copy(), Rl.copy()
            Pq[o], Rqs[o] = pq, Rq
            if op.grasp.is_top or not overhung(Pq, Rqs, half, o):
                down = approach_height(Pl, Rl, half, rad, o, pq, clearance, reach=APPROACH_REACH)
            else:
                down = side(Pq, Rqs, o, pq, axq, SIDE_RISE)
            ends += [(pg, up, leave, ax), (pq, down, arrive, axq)]
            Rs = (Rg, Rq)
        else:  # the gripper leaves the object it released, and comes down onto the next one
            Kf = chain.fk(np.vstack([a, b]))
            g = chain.index[chain.gripper]
            if spec.op > 0:
                pop = ops[spec.op - 1]
                prev = names[pop.obj]
                if pop.grasp.is_top:
                    up = approach_height(Pr, Rr, half, rad, prev, Pr[prev], clearance, reach=APPROACH_REACH)
                    ends.append((Kf.p[0, g], up, leave, down_z))
                else:  # back out the way the hand came in at the placement
                    axp = Kf.R[0, g][:, 2].copy()
                    axp[2] = 0.0
                    axp /= max(float(np.linalg.norm(axp)), 1e-12)
                    ends.append((Kf.p[0, g], side(Pr, Rr, prev, Pr[prev], axp, 0.0), leave, axp))
            if op.grasp.is_top:
                down = approach_height(Pl, Rl, half, rad, o, Pl[o], clearance, reach=APPROACH_REACH)
                ends.append((Kf.p[1, g], down, arrive, down_z))
            else:
                ax = op.grasp.approach(Rl[o])
                ends.append((Kf.p[1, g], side(Pl, Rl, o, Pl[o], ax, 0.0), arrive, ax))
        # leaving: slices 0..J-1 at 1..J / J of the lift; arriving: slice S-2-j at j / J
        # of the lift (S-2 and S-1 rest at b)
        hand = []
        for p0, lift, t, hz in ends:
            times.append(t)
            pos.append(_ramp_targets(p0, lift, J))
            hand.append(np.tile(hz, (J, 1)))
            if spec.carry:
                R = Rs[0] if t[0] == 0 else Rs[1]
                axes.append(np.repeat(np.r_[R[:, 0], R[:, 2]][None], J, axis=0))
        tt = np.concatenate(times)
        P.add(FramePosition(chain, frame), tt, EQ, target=np.concatenate(pos), name="vertical-approach")
        # between the ramps, stay above the top of both: up first, across, then down (a
        # smoothed path that cut the corner from the traverse to a ramp top swept a wide
        # board through the post it was about to rest on)
        tops = [float(x[-1, 2]) for x in pos]
        first = J if any(t[0] == 0 for t in times) else 0
        mid = np.arange(first, steps - 2 - J)
        if mid.size:
            P.add(FrameHeight(chain, frame), mid, INEQ, scale=-1.0, target=np.full((mid.size, 1), max(tops)),
                  name="above-ramps")
        if spec.carry:
            P.add(FrameOrientation(chain, MANIP), tt, EQ, target=np.concatenate(axes), name="upright-approach")
        else:
            P.add(FrameAxis(chain, chain.gripper), tt, EQ, target=np.concatenate(hand), name="hand-down")
        # the hand may touch the object it comes down onto or leaves, and that object's
        # close neighbours (posts packed side by side), only while on the vertical ramp
        if sched.touch is not None:
            Pe, Re = Pl.copy(), Rl.copy()
            Pe[o], Re[o] = (np.asarray(op.p, float), np.asarray(op.R, float)) if spec.carry else (Pl[o], Rl[o])
            sched.touch[k + steps - J - 2:, _near(Pe, Re, half, o)] = True
            if spec.carry:
                sched.touch[k: k + J, _near(Pr, Rr, half, o)] = True
            elif spec.op > 0:
                prev = names[ops[spec.op - 1].obj]
                sched.touch[k: k + J, _near(Pr, Rr, half, prev)] = True
        # the held object may touch its old and new supporters only while leaving and arriving
        if spec.carry:
            sups = op.place_support if isinstance(op.place_support, tuple) else (op.place_support,)
            cols = [names[x] for x in (op.pick_support, *sups) if x in names]
            sched.contact[k + J + 1: k + steps - J - 1, cols] = False
    coll = Collisions(chain, bodies, sched, margin=margin, grasp_margin=margin)
    P.add(coll, allt, INEQ, name="collisions")
    return PhaseProblem(P, coll, sched)


def _near(P: np.ndarray, R: np.ndarray, half: np.ndarray, o: int, within: float = 0.03) -> np.ndarray:
    """Object ``o`` and the objects within ``within`` of it (a separating-axis lower bound)."""
    from hybrid.komo.collisions import _sat_lower_bound

    O = P.shape[0]
    lb = _sat_lower_bound(np.broadcast_to(R[o], (O, 3, 3)), np.broadcast_to(P[o], (O, 3)),
                          np.broadcast_to(half[o], (O, 3)), R, P, half)
    out = lb < within
    out[o] = True
    return out


# ----------------------------------------------------------------------------- initial paths


def linear_init(a: np.ndarray, b: np.ndarray, steps: int, mcols: np.ndarray) -> np.ndarray:
    s = (np.arange(1, steps + 1) / steps)[:, None]
    X = a[None] + s * (b - a)[None]
    X[:, mcols] = b[mcols]
    return X


def lift_column(chain: Chain) -> int | None:
    """The column of a vertical prismatic lift right under a planar base (the default
    robot's layout), else None: only then is "straight up" one joint."""
    if len(chain.joints) < 2:
        return None
    j0, j1 = chain.joints[0], chain.joints[1]
    if j0.type == "planar" and j1.type == "prismatic" and np.allclose(j1.axis, [0, 0, 1]) and j1.parent == 0:
        return j1.offset
    return None


def lowest_point(coll: Collisions, X: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per configuration, the lowest z of any robot link shape or of the held object
    (bounding spheres: a lower bound)."""
    _, _RL, cL, _RO, cO, h, _ = coll.poses(X, t)
    low = (cL[..., 2] - coll._rL[None]).min(axis=1)
    hb = np.flatnonzero(h >= 0)
    if hb.size:
        low[hb] = np.minimum(low[hb], cO[hb, h[hb], 2] - coll._rO[h[hb]])
    return low


def lift_traverse_lower(chain: Chain, coll: Collisions, a: np.ndarray, b: np.ndarray, steps: int,
                        extra: float = 0.0) -> np.ndarray | None:
    """Up on the lift until the robot and the held object are above every object top
    (+ :data:`TRAVERSE_CLEARANCE` + ``extra``), base and arm to ``b``'s at that height,
    then down: ``steps`` slices, the last equal to ``b``; None without a lift."""
    lc = lift_column(chain)
    if lc is None:
        return None
    mcols = chain.manip_columns()
    sched = coll.schedule
    k = sched.k
    top = float((sched.p[k:, :, 2] + np.array([bd.half[2] for bd in coll.bodies])[None]).max())
    ends = np.vstack([a, b])
    ends[:, mcols] = b[mcols]
    t = np.array([0, steps - 1])
    low = lowest_point(coll, ends, t)
    z = max(float(a[lc]), float(b[lc]), *(ends[:, lc] + top + TRAVERSE_CLEARANCE + extra - low))
    z = min(z, float(chain.limits[lc, 1]))
    a1, b1 = a.copy(), b.copy()
    a1[mcols] = b1[mcols] = b[mcols]
    a1[lc] = b1[lc] = z
    a0 = a.copy()
    a0[mcols] = b[mcols]
    pts = [a0, a1, b1, b.copy()]
    w = np.ones(chain.n)
    w[mcols] = 0.0
    L = np.array([float(np.sqrt((w * (q1 - q0) ** 2).sum())) for q0, q1 in itertools.pairwise(pts)])
    if L.sum() < 1e-12:
        return linear_init(a, b, steps, mcols)
    # arc-length samples along the polyline, ending at rest at b (the last two slices)
    cum = np.r_[0.0, np.cumsum(L)]
    s = np.minimum(np.arange(1, steps + 1) / (steps - 1), 1.0) * cum[-1]
    seg = np.minimum(np.searchsorted(cum, s, side="right") - 1, 2)
    u = np.where(L[seg] > 0, (s - cum[seg]) / np.where(L[seg] > 0, L[seg], 1.0), 1.0)
    P0, P1 = np.array(pts[:-1]), np.array(pts[1:])
    X = P0[seg] + u[:, None] * (P1[seg] - P0[seg])
    X[-1] = b
    X[:, mcols] = b[mcols]
    return X


# ----------------------------------------------------------------------------- checks


def sweep_clearance(coll: Collisions, X: np.ndarray, start: np.ndarray, points: int = 4) -> float:
    """Smallest signed distance at ``points`` configurations between consecutive slices
    (from the phase's start), over the pairs KOMO constrains. Intervals that cross a
    switch (the grasp at the last slice of a transit) are skipped: the gripper is
    meant to touch the object there, and the vertical approach keeps them straight."""
    T = X.shape[0]
    prev = np.vstack([np.asarray(start, float)[None], X[:-1]])
    prev[0, :] = np.where(np.isin(np.arange(X.shape[1]), coll.chain.manip_columns()), X[0], prev[0])
    s = (np.arange(1, points + 1) / (points + 1))[:, None, None]
    sched = coll.schedule
    h = sched.holder[sched.k:]
    hp = sched.holder[sched.k - 1: sched.k - 1 + T]
    keep = hp == h
    Xs = (prev[None] + s * (X - prev)[None])[:, keep].reshape(-1, X.shape[1])
    ts = np.tile(np.arange(T)[keep], points)
    if ts.size == 0:
        return float("inf")
    dmin, cmin = coll.clearance(Xs, ts)
    dslice, cslice = coll.clearance(X, np.arange(T))
    return float(min(dmin, cmin, dslice, cslice))


# ----------------------------------------------------------------------------- solving


@dataclass(frozen=True)
class PhaseSettings:
    steps: int = 20
    max_steps: int = 80
    margin: float = 0.02  # m: collision margin at the slices
    clearance: float = 0.05  # m: the vertical lift / descent at least
    options: SolverOptions | None = None


def _attempts(chain: Chain, settings: PhaseSettings) -> list[tuple[str, int, float]]:
    """(initial path, steps, extra traverse height) in the order tried (a refinement
    of a path that sweeps between its slices is inserted after the attempt)."""
    out = []
    if lift_column(chain) is not None:
        out += [("lift-traverse-lower", settings.steps, 0.0)]
    out += [("linear", settings.steps, 0.0)]
    if lift_column(chain) is not None and 2 * settings.steps <= settings.max_steps:
        out.append(("lift-traverse-lower", 2 * settings.steps, 0.2))
    return out


def upsample(X: np.ndarray, start: np.ndarray, mcols: np.ndarray) -> np.ndarray:
    """Each slice interval split in two (the midpoint, then the slice): a finer grid
    started from the current path."""
    prev = np.vstack([np.asarray(start, float)[None], X[:-1]])
    prev[0, mcols] = X[0, mcols]
    out = np.empty((2 * X.shape[0], X.shape[1]))
    out[0::2] = 0.5 * (prev + X)
    out[1::2] = X
    return out


def solve_phase(chain: Chain, bodies: list[Body], ops: Sequence[PickPlace], spec: PhaseSpec,
                settings: PhaseSettings, deadline: float | None = None,
                attempts: Sequence[tuple[str, int, float]] | None = None) -> PhaseResult:
    """Try the attempts in order until one phase path is feasible (KOMO's tolerances)
    and clear between its slices. A path that is feasible at its slices but sweeps
    through something between them is refined on a grid twice as fine, started from
    itself (up to ``max_steps``). An unsmoothed lift-traverse-lower path that is
    clear everywhere is the last resort (it is executable: straight segments
    between rests)."""
    from hybrid.motion.manip import KOMO_OPTIONS

    t0 = time.perf_counter()
    opts = settings.options or KOMO_OPTIONS
    tried: list[str] = []
    best: PhaseResult | None = None
    raws: list[tuple[PhaseProblem, np.ndarray, int]] = []
    mcols = chain.manip_columns()
    queue = list(attempts if attempts is not None else _attempts(chain, settings))
    x_next: np.ndarray | None = None
    while queue:
        init, steps, extra = queue.pop(0)
        if deadline is not None and time.perf_counter() > deadline:
            tried.append("deadline")
            break
        probe = build_phase(chain, bodies, ops, spec, steps, None, settings.margin, settings.clearance)
        X0 = None
        if init == "refine" and x_next is not None:
            X0 = x_next
        elif init == "lift-traverse-lower":
            X0 = lift_traverse_lower(chain, probe.collisions, spec.a, spec.b, steps, extra)
            if X0 is not None:
                raws.append((probe, X0, steps))
        if X0 is None:
            X0 = linear_init(spec.a, spec.b, steps, mcols)
        probe.problem.x_init = X0
        res = solve(probe.problem.nlp(), options=SolveOptions(al=opts))
        X = res.x.reshape(steps, chain.n)
        sweep = sweep_clearance(probe.collisions, X, spec.a) if res.feasible else -np.inf
        ok = bool(res.feasible and sweep >= -SWEEP_TOL)
        tried.append(f"{init}@{steps}: " + ("ok" if ok else (res.status if not res.feasible
                                                              else f"sweep {-sweep * 1000:.1f} mm")))
        out = PhaseResult(spec.index, ok, X, steps, "feasible" if ok else tried[-1], tuple(tried), res.sos,
                          res.max_eq, res.max_ineq, sweep, res.iterations, res.evaluations,
                          probe.schedule.holder[ORDER:].copy(), probe.schedule.R[ORDER:].copy(),
                          probe.schedule.p[ORDER:].copy(), time.perf_counter() - t0, tuple(res.history))
        if ok:
            return out
        if best is None:
            best = out
        if res.feasible and 2 * steps <= settings.max_steps:  # clear at the slices only: refine it
            x_next = upsample(X, spec.a, mcols)
            queue.insert(0, ("refine", 2 * steps, 0.0))
    for probe, X0, steps in raws:  # an unsmoothed initial path, when clear everywhere
        chk = _raw_if_clear(probe, chain, spec, X0)
        if chk is not None:
            tried.append(f"lift-traverse-lower@{steps} unsmoothed: ok")
            return PhaseResult(spec.index, True, X0, steps, "feasible (unsmoothed initial path)",
                               tuple(tried), 0.0, chk[0], chk[1], chk[2], 0, 0,
                               probe.schedule.holder[ORDER:].copy(), probe.schedule.R[ORDER:].copy(),
                               probe.schedule.p[ORDER:].copy(), time.perf_counter() - t0)
    assert best is not None
    return PhaseResult(best.index, False, best.q, best.steps, "; ".join(tried), tuple(tried), best.sos,
                       best.max_eq, best.max_ineq, best.clearance, best.iterations, best.evaluations,
                       best.holder, best.R, best.p, time.perf_counter() - t0)


def _raw_if_clear(pp: PhaseProblem, chain: Chain, spec: PhaseSpec, X0: np.ndarray,
                  points: int = 9) -> tuple[float, float, float] | None:
    """(max|eq|, max ineq, sweep) of an unsmoothed initial path when it meets every
    constraint but the vertical-approach ramps (it moves straight up and down on the
    lift instead) and is clear between slices at ``points`` sub-steps; else None."""
    nlp = pp.problem.nlp()
    phi, _ = nlp.evaluate(X0.ravel())
    types = nlp.types
    sl = nlp.term_slices()
    skip = np.zeros(phi.size, bool)
    for name in ("vertical-approach", "upright-approach", "hand-down", "above-ramps"):
        if name in sl:
            skip[sl[name]] = True
    eq = np.abs(phi[(types == EQ) & ~skip]).max(initial=0.0)
    ineq = phi[(types == INEQ) & ~skip].max(initial=0.0)
    if eq > 1e-4 or ineq > 1e-4:
        return None
    sweep = sweep_clearance(pp.collisions, X0, spec.a, points=points)
    if sweep < -SWEEP_TOL:
        return None
    return float(eq), float(ineq), float(sweep)


def phase_specs(K: np.ndarray, start: np.ndarray) -> list[PhaseSpec]:
    """The 2M phases of M manipulations from the keyframes (2M, n)."""
    K = np.asarray(K, float)
    prev = np.vstack([np.asarray(start, float)[None], K[:-1]])
    return [PhaseSpec(i, i // 2, bool(i % 2), prev[i], K[i]) for i in range(K.shape[0])]


def solve_phases(chain: Chain, bodies: list[Body], ops: Sequence[PickPlace], K: np.ndarray, start: np.ndarray,
                 settings: PhaseSettings, deadline: float | None = None,
                 solve_one: Callable[..., PhaseResult] | None = None) -> list[PhaseResult]:
    """Every phase, each on its own; a failing phase does not stop the others (so the
    report shows which ones fail), except at the deadline."""
    fn = solve_one or solve_phase
    out = []
    for spec in phase_specs(K, start):
        out.append(fn(chain, bodies, ops, spec, settings, deadline=deadline))
    return out
