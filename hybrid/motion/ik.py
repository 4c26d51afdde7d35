"""The keyframe warm start of an arm without a lift: batched damped-least-squares IK.

Why a warm start at all: from the home pose alone KOMO's keyframe problem stalls for
a 7-joint arm (every grasp and place far away at once). Why several seeds: one
seed (the start) reaches a top grasp, but a side grasp wants the wrist *behind* the
object along the horizontal approach, and from the home pose (hand down) the
nearest IK solution often folds the forearm into the robot's own base or the table
(measured on the Panda's blocks-4 with ``grasps: [side-x]``: from home, the place
keyframes ended 0.07-0.11 m off their targets, and the keyframe solve stalled with
link 6 2 cm inside link 0 and the wrist within the table's margin). So each
manipulation whose first guess misses its targets or collides is solved again from
more seeds at once (the IK is batched over keyframes x seeds): one that first
reaches a point ``RETREAT`` back along the approach (the wrist comes in the way the
hand will), and random configurations within the joint limits (a fixed generator:
the same guess every run), each place then started from its grasp's posture (the
start's nearest place posture was often another branch of the arm, measured on the
Panda shelf demo: link 5 through link 0 at the tray); the manipulation keeps the
seed with the smallest target error plus collision depth (the keyframe problem's own
collision feature). A
manipulation the first guess already solves keeps it, so plans that needed no
second seed are unchanged.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from hybrid.komo.collisions import Body, Collisions
from hybrid.komo.kin import Chain, cross
from hybrid.motion.manip import PickPlace, build_schedule

SEEDS = 24  # random seeds per manipulation the first guess fails (besides the retreat seed)
RETREAT = 0.12  # m: the retreat seed's first target, back along the approach
TOLERANCE = 1e-3  # target error (m, rad) and collision depth (m) a guess may keep


def ik_guess(chain: Chain, bodies: list[Body], ops: list[PickPlace], X: np.ndarray,
             grasp_offset: float = 0.0, seeds: int = SEEDS, margin: float = 0.02) -> np.ndarray:
    """Keyframes (2M, n) by inverse kinematics, all grasps at once and then all
    places: at a grasp the gripper frame ``grasp_depth`` inside the face it
    approaches, z along the approach, the fingers along the grasp's closing axis; at
    the place the same gripper pose relative to the object, moved with it (so the
    manipulation frame, the object's pose in the gripper, is constant in hand, as the
    in-hand term wants). Manipulations this misses (target error or collision depth
    above :data:`TOLERANCE`) are retried from ``seeds`` more seeds (module doc)."""
    X = np.array(X, float)
    M = len(ops)
    if M == 0:
        return X
    sched = build_schedule(bodies, ops, 2 * M, 0, 1)
    names = {b.name: i for i, b in enumerate(bodies)}
    o = np.array([names[op.obj] for op in ops])
    Rp, pp = sched.R[2 * np.arange(M), o], sched.p[2 * np.arange(M), o]  # where each object is picked
    half = np.array([bodies[i].half for i in o])
    out, err = _keyframes(chain, ops, X, Rp, pp, half, grasp_offset)
    if seeds <= 0:
        return out
    coll = Collisions(chain, bodies, sched, margin=margin)
    t = np.arange(2 * M)
    bad = _per_op(err + _depth(coll, out, t), M) > TOLERANCE
    if not bad.any():
        return out
    idx = np.flatnonzero(bad)
    S = seeds + 1
    mc = chain.manip_columns()
    rc = np.setdiff1d(np.arange(chain.n), mc)
    lo, hi = chain.limits[rc, 0], chain.limits[rc, 1]
    rng = np.random.default_rng(0)
    Xs = np.repeat(X[None], S, axis=0)  # (S, 2M, n)
    Xs[1:, :, rc] = rng.uniform(np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi),
                                size=(S - 1, 1, rc.size))
    rows = np.sort(np.concatenate([2 * idx, 2 * idx + 1]))
    sub = [ops[i] for i in idx] * S
    cand, cerr = _keyframes(chain, sub, Xs[:, rows].reshape(-1, chain.n), np.tile(Rp[idx], (S, 1, 1)),
                            np.tile(pp[idx], (S, 1)), np.tile(half[idx], (S, 1)), grasp_offset,
                            retreat=np.repeat(np.arange(S) == 0, len(idx)), from_grasp=True)
    # score each seed's rows in the whole schedule (where every other object is then)
    full = np.repeat(out[None], S, axis=0)
    full[:, rows] = cand.reshape(S, len(rows), chain.n)
    depth = _depth(coll, full.reshape(-1, chain.n), np.tile(t, S)).reshape(S, 2 * M)[:, rows]
    score = (cerr.reshape(S, len(rows)) + depth).reshape(S, len(idx), 2).sum(axis=2)  # (S, bad ops)
    best = np.argmin(score, axis=0)
    keep = score[best, np.arange(len(idx))] < _per_op(err + _depth(coll, out, t), M)[idx]
    for j in np.flatnonzero(keep):  # a handful of manipulations: not a per-step loop
        i, s = idx[j], best[j]
        out[2 * i: 2 * i + 2] = full[s, 2 * i: 2 * i + 2]
    return out


def _per_op(v: np.ndarray, M: int) -> np.ndarray:
    return v.reshape(M, 2).sum(axis=1)


def _depth(coll: Collisions, X: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per configuration, the summed violation of the collision feature's slots."""
    y, _ = coll.evaluate(X, t)
    return np.maximum(y, 0.0).sum(axis=1)


def _keyframes(chain: Chain, ops: list[PickPlace], X: np.ndarray, Rp: np.ndarray, pp: np.ndarray,
               half: np.ndarray, grasp_offset: float,
               retreat: np.ndarray | None = None, from_grasp: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One guess per manipulation (rows 2i, 2i+1 of ``X``: its grasp and place), the
    objects picked at (Rp, pp); ``retreat`` marks manipulations whose grasp is first
    solved ``RETREAT`` back along the approach; ``from_grasp``: each place's IK starts
    at its grasp's solution (the same arm posture, the object moved), else at its own
    row of ``X``. Returns the keyframes and each row's remaining target error."""
    from hybrid.world.rotations import matrix_to_rotvec

    mc = chain.manip_columns()
    depth = float(getattr(chain, "grasp_depth", 0.0))
    X = np.array(X, float)
    X[:, mc] = 0.0
    g = chain.index[chain.gripper]
    a = np.array([op.grasp.approach(R) for op, R in zip(ops, Rp)])
    w = np.array([_normal(op, R) for op, R in zip(ops, Rp)])
    top = pp - a * np.array([[op.grasp.reach(h) + grasp_offset - depth] for op, h in zip(ops, half)])
    side = _side_frames(a, ops)
    if retreat is not None and retreat.any():
        back = np.where(retreat[:, None], top - RETREAT * a, top)
        X[0::2], _ = _ik(chain, X[0::2], back, None, axis=a, R_side=side, normal=w)
    X[0::2], eg = _ik(chain, X[0::2], top, None, axis=a, R_side=side, normal=w)
    K = chain.fk(X[0::2])
    Rg, pg = K.R[:, g], K.p[:, g]
    Rq = np.array([np.asarray(op.R, float) for op in ops])
    pq = np.array([np.asarray(op.p, float) for op in ops])
    Rrel = Rq @ np.swapaxes(Rp, 1, 2)  # the object's motion from pick to place, applied to the hand
    Xq = X[1::2] if not from_grasp else X[0::2]
    X[1::2], ep = _ik(chain, Xq, pq + np.einsum("mij,mj->mi", Rrel, pg - pp), Rrel @ Rg)
    K = chain.fk(X)
    Rg, pg = K.R[:, g], K.p[:, g]
    Ro = np.repeat(Rp, 2, axis=0)
    Ro[1::2] = Rq
    po = np.repeat(pp, 2, axis=0)
    po[1::2] = pq
    X[:, mc[:3]] = np.einsum("bji,bj->bi", Rg, po - pg)
    X[:, mc[3:]] = np.array([matrix_to_rotvec(Rg[k].T @ Ro[k]) for k in range(len(X))])
    err = np.empty(len(X))
    err[0::2], err[1::2] = eg, ep
    return X, err


def _normal(op: PickPlace, R: np.ndarray) -> np.ndarray:
    """The grasp's roll normal at the pick (NaN: a free roll)."""
    w = op.grasp.roll_normal(R)
    return np.full(3, np.nan) if w is None else w


def _side_frames(a: np.ndarray, ops: list[PickPlace]) -> np.ndarray | None:
    """Gripper rotations for the side grasps among ``ops`` whose roll is free (z
    along the approach ``a``, y horizontal: a hand that closes along y then holds the
    object's vertical sides, its fingers clear of the support), NaN rows otherwise;
    None when there are none."""
    side = np.array([not op.grasp.is_top and op.grasp.close is None for op in ops])
    if not side.any():
        return None
    y = np.cross(np.array([0.0, 0.0, 1.0]), a)
    y /= np.maximum(np.linalg.norm(y, axis=1, keepdims=True), 1e-12)
    R = np.stack([np.cross(y, a), y, a], axis=2)
    R[~side] = np.nan
    return R


def _ik(chain: Chain, X: np.ndarray, p_tgt: np.ndarray, R_tgt: np.ndarray | None,
        iterations: int = 80, damping: float = 0.05, axis: np.ndarray | None = None,
        R_side: np.ndarray | None = None, normal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares for the gripper frame, batched: position ``p_tgt`` and the
    rotation ``R_tgt`` (None: only z along ``axis``, by default down; rows of ``R_side``
    that are not NaN: that whole rotation; rows of ``normal`` that are not NaN: also
    the gripper's y orthogonal to it, either sign), joints clipped to their limits.
    Returns the configurations and each row's remaining error (max abs, m and rad)."""
    mc = chain.manip_columns()
    rc = np.setdiff1d(np.arange(chain.n), mc)
    lo, hi = chain.limits[rc, 0], chain.limits[rc, 1]
    g = chain.index[chain.gripper]
    lam = damping ** 2 * np.eye(6)
    X = np.array(X, float)
    roll = None if normal is None else ~np.isnan(normal[:, 0])

    def error(X: np.ndarray):  # (B, 6) position and rotation error, and the FK it was read from
        K = chain.fk(X)
        p, R = K.p[:, g], K.R[:, g]
        if R_tgt is None:
            er = cross(R[:, :, 2], np.array([0.0, 0.0, -1.0]) if axis is None else axis)
            if R_side is not None:
                full = ~np.isnan(R_side[:, 0, 0])
                er[full] = 0.5 * sum(cross(R[full, :, i], R_side[full, :, i]) for i in range(3))
            if roll is not None and roll.any():
                # rotate y towards its projection off the normal: -(y.w) y x w
                y, wn = R[roll, :, 1], cast(np.ndarray, normal)[roll]
                er[roll] += -np.einsum("bc,bc->b", y, wn)[:, None] * cross(y, wn)
        else:
            er = 0.5 * cast(np.ndarray, sum(cross(R[:, :, i], R_tgt[:, :, i]) for i in range(3)))
        return np.concatenate([p_tgt - p, er], axis=1), K, p

    for _ in range(iterations):
        e, K, p = error(X)
        if np.abs(e).max() < 1e-5:
            break
        J = np.concatenate([K.pos_jac(g, p), K.ang_jac(g)], axis=1)[:, :, rc]  # (B, 6, r)
        Jt = np.swapaxes(J, 1, 2)
        dq = (Jt @ np.linalg.solve(J @ Jt + lam, e[..., None]))[..., 0]
        X[:, rc] = np.clip(X[:, rc] + np.clip(dq, -0.3, 0.3), lo, hi)
    else:
        e, _, _ = error(X)
    return X, np.abs(e).max(axis=1)
