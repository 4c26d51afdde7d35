"""Pick-and-place sequences as KOMO problems across kinematic switches (paper section 4.2).

x_t = (robot joints, 6-DoF manipulation frame m). Manipulation i has two phases
(approach, carry) of ``steps`` slices each; it grasps at t_g = (2i+1)S - 1 and
places at t_p = (2i+2)S - 1. Terms:

- control cost: squared velocities (order 1, keyframes) or accelerations (order 2, path);
- a weak homing prior on the arm joints, joint limits (INEQ);
- grasp: pose of m == the object's current pose at t_g (9 EQ rows, :class:`FramePose`),
  the gripper's z along the grasp's approach and, for a two-finger hand, its closing
  axis orthogonal to the grasp's roll normal (:class:`FrameAxisNormal`, 1 row);
- in hand: zero velocity of m on (t_g, t_p] (EQ, order 1), and the grasp point
  inside the object (|m translation| <= bound, INEQ);
- place: pose of m == the given placement at t_p (from level 1);
- collisions (a fixed number of INEQ slots per slice, :class:`Collisions`).

The held object's pose is always m's pose, every other object is at its last
placement: long-range dependencies never appear, so the Jacobian stays banded.
Every multi-manipulation term is ONE term with per-slice targets, so evaluation
cost does not grow with a Python loop over manipulations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid.komo.collisions import Body, Collisions, Schedule, _sat_lower_bound
from hybrid.komo.features import JointLimits, JointState
from hybrid.komo.kin import Chain
from hybrid.komo.nlp import EQ, INEQ, SOS
from hybrid.komo.problem import KOMOProblem
from hybrid.komo.solver import SolverOptions
from hybrid.komo.world_features import FrameAxis, FrameAxisNormal, FramePose, pose_target
from hybrid.motion.grasps import TOP, Grasp

#: Keyframe settings (level 2), tuned on ``hybrid bench komo`` for N = 1..32: Levenberg-
#: Marquardt (one evaluation per step) whose steps see the INEQ rows they would violate
#: (``ineq_activation``: joint limits, the grasp box and collision slots otherwise make
#: the model overshoot) and never leave where the linearization holds (``max_step``,
#: paid in linear solves, not evaluations); violations to 5e-4 (half the feasibility
#: tolerance) with a 1e-3 step floor, and an inner loop that ends once a step gains
#: less than 2 x its step tolerance (relative): polishing an outer iteration whose
#: multipliers are about to change anyway is wasted (-20% evaluations, +0.6% cost at
#: worst). Measured: 20-30 evaluations for 10-32 objects instead of 60-100, the cost
#: within 1% of the tighter line-search settings.
KEYFRAME_OPTIONS = SolverOptions(rho=200.0, constraint_tol=5e-4, sos_rel_tol=1e-3, step_tol_first=3e-2,
                                 step_tol=1e-3, rel_decrease_factor=2.0, step_control="lm",
                                 ineq_activation=1, max_step=0.5)

#: Solver settings for manipulation problems (levels 2 and 3), tuned on ``hybrid bench
#: komo``: starting at rho = 100 keeps a feasible keyframe guess nearly feasible, and
#: the looser first inner tolerance / relative cost stop cut evaluations by ~40% for
#: <0.1% (keyframes) to ~6% (paths) higher cost; feasibility is still judged strictly.
#: ``max_step=0.5`` damps Gauss-Newton steps that would move a coordinate by more than
#: 0.5 before evaluating them (measured on the 16-32 object paths from two different
#: keyframe solutions: 20-45% fewer evaluations at the same cost), and
#: ``damping_hysteresis`` stops the damping from alternating between a full step and a
#: 1% step in slow tails (N = 1..32 paths from two keyframe sets: 26-35% fewer
#: evaluations in total, the same costs).
#: Keyframe problems (level 2) are solved with :data:`KEYFRAME_OPTIONS` instead: on full
#: paths the same LM settings stop in a worse local optimum (acceleration cost 14 instead
#: of 0.3 for 25 objects), so the path keeps the line search.
KOMO_OPTIONS = SolverOptions(rho=100.0, constraint_tol=1e-4, sos_rel_tol=1e-3, step_tol_first=3e-2,
                             max_step=0.5, damping_hysteresis=True)


@dataclass(frozen=True)
class PickPlace:
    """Move ``obj`` from ``pick_support`` onto ``place_support`` at pose (R, p).

    ``place_support`` may name several supporters (a board on two posts) as a
    tuple: the held object may touch each of them while it is placed."""

    obj: str
    pick_support: str
    place_support: str | tuple[str, ...]
    R: np.ndarray
    p: np.ndarray
    grasp: Grasp = TOP  # how the hand holds it (hybrid.motion.grasps)


@dataclass
class ManipulationProblem:
    """The built problem plus what is needed to interpret its solution."""

    problem: KOMOProblem
    chain: Chain
    bodies: list[Body]
    collisions: Collisions
    grasp_times: np.ndarray
    place_times: np.ndarray
    steps: int
    robot_columns: np.ndarray


ARRIVAL_TOUCH = 0.03  # m: objects this close to a placement (a lower bound) may touch it on arrival


def build_schedule(bodies: list[Body], ops: list[PickPlace], T: int, k: int, steps: int) -> Schedule:
    names = {b.name: i for i, b in enumerate(bodies)}
    O, Tk = len(bodies), T + k
    holder = np.full(Tk, -1, np.int64)
    R = np.broadcast_to(np.array([b.R for b in bodies]), (Tk, O, 3, 3)).copy()
    p = np.broadcast_to(np.array([b.p for b in bodies]), (Tk, O, 3)).copy()
    contact = np.zeros((Tk, O), dtype=bool)
    touch = np.zeros((Tk, O), dtype=bool)
    floor = np.zeros((Tk, O))
    half = np.array([b.half for b in bodies])
    for i, op in enumerate(ops):
        o = names[op.obj]
        tg, tp = (2 * i + 1) * steps - 1 + k, (2 * i + 2) * steps - 1 + k
        holder[tg: tp + 1] = o
        R[tp + 1:, o] = op.R
        p[tp + 1:, o] = op.p
        contact[tg: tp + 1, names[op.pick_support]] = True
        sups = op.place_support if isinstance(op.place_support, tuple) else (op.place_support,)
        contact[tg: tp + 1, [names[s] for s in sups]] = True
        touch[tg - 1, o] = True  # the gripper is at the object one slice before the grasp...
        if tp + 1 < Tk:
            touch[tp + 1, o] = True  # ...and one slice after the release
        # while it arrives (the last quarter of its carry), it may touch the objects it
        # rests against in the end configuration: level 1 packs posts side by side with
        # no gap, and the collision margin there made such a place infeasible by exactly
        # the margin (p[tp] holds every earlier placement, this one is at op.p)
        # (p[tp] holds every earlier placement, this one is at op.p). Which objects: those
        # whose separating-axis lower bound to the placement is within ARRIVAL_TOUCH, i.e.
        # where a collision margin could conflict with the place itself
        end = p[tp].copy()
        end[o] = op.p
        Rend = R[tp].copy()
        Rend[o] = op.R
        lb = _sat_lower_bound(np.broadcast_to(Rend[o], (O, 3, 3)), np.broadcast_to(end[o], (O, 3)),
                              np.broadcast_to(half[o], (O, 3)), Rend, end, half)
        nbr = lb < ARRIVAL_TOUCH
        nbr[o] = False
        arrive = slice(max(tp - max(1, steps // 4), 0), tp + 1)
        contact[arrive, nbr] = True
        # as close as level 1 put them, by the feature's own estimate, less 0.5 mm
        floor[arrive, nbr] = np.minimum(floor[arrive, nbr], lb[nbr] - 5e-4)
    return Schedule(holder, R, p, contact, k, touch, floor)


def build(
    chain: Chain,
    bodies: list[Body],
    ops: list[PickPlace],
    start: np.ndarray,
    steps: int = 1,
    order: int = 1,
    margin: float = 0.02,
    control_scale: float = 1.0,
    manip_scale: float = 0.3,
    home_scale: float = 0.05,
    x_init: np.ndarray | None = None,
    rest_at_switches: bool = False,
) -> ManipulationProblem:
    """Keyframes: ``steps=1, order=1``; full path: ``steps=20, order=2``.

    ``rest_at_switches`` (paths only) adds the paper's "zero velocities during pick
    and place": every phase ends at rest (x_t = x_{t-1} at each grasp and place
    slice), so phase durations can be rescaled independently afterwards."""
    M = len(ops)
    T = 2 * M * steps
    n = chain.n
    mcols = chain.manip_columns()
    rcols = np.setdiff1d(np.arange(n), mcols)
    start = np.asarray(start, float)
    P = KOMOProblem(T=T, n=n, prefix=np.repeat(start[None], order, axis=0), tau=1.0,
                    kind="keyframes" if steps == 1 else "path")
    P.x_init = x_init
    allt = slice(None)
    add_robot_terms(P, chain, order, control_scale, home_scale)
    P.add(JointState(mcols), allt, SOS, order=order, scale=manip_scale, name="control-manip")

    names = {b.name: i for i, b in enumerate(bodies)}
    tg = (2 * np.arange(M) + 1) * steps - 1
    tp = (2 * np.arange(M) + 2) * steps - 1
    sched = build_schedule(bodies, ops, T, order, steps)
    # where each object is when grasped: its last placement before t_g
    grasp_targets = np.array([pose_target(sched.R[t + order, names[op.obj]], sched.p[t + order, names[op.obj]])
                              for t, op in zip(tg, ops)])
    place_targets = np.array([pose_target(op.R, op.p) for op in ops])
    pose = FramePose(chain, "manip")
    P.add(pose, tg, EQ, target=grasp_targets, name="grasp")
    P.add(pose, tp, EQ, target=place_targets, name="place")
    held = np.concatenate([np.arange(a + 1, b + 1) for a, b in zip(tg, tp)])
    P.add(JointState(mcols), held, EQ, order=1, name="in-hand")
    # each op's grasp (top: the gripper frame on the object's top face, pointing down into
    # it; side: on the face it comes from, pointing horizontally into it), within a quarter
    # of the face's smaller half-width of its centre (in-hand keeps it so while held)
    # (and across a hand's fingers no further off than keeps the object between them)
    width = getattr(chain, "grasp_width", None)
    bound = np.array([op.grasp.lateral_xy(bodies[names[op.obj]].half, width) for op in ops])
    tcols = mcols[:2]
    P.add(JointState(tcols), tg, INEQ, scale=1.0, target=bound, name="grasp-in-object+")
    P.add(JointState(tcols), tg, INEQ, scale=-1.0, target=-bound, name="grasp-in-object-")
    # the gripper frame grasp_depth inside the face (the robot entry's: 0 for a pad, a
    # few cm for fingers whose pads must hold the sides)
    depth = float(getattr(chain, "grasp_depth", 0.0))
    P.add(JointState(mcols[2:3]), tg, EQ,
          target=np.array([[op.grasp.reach(bodies[names[op.obj]].half) - depth] for op in ops]),
          name="grasp-on-top")
    approach = np.array([op.grasp.approach(sched.R[t + order, names[op.obj]]) for t, op in zip(tg, ops)])
    P.add(FrameAxis(chain, chain.gripper), tg, EQ, target=approach, name="grasp-from-above")
    # a two-finger hand's roll (hybrid.motion.grasps): its closing axis y orthogonal to the
    # grasp's roll normal, so the fingers hold two opposite faces, not an edge or a diagonal
    rolled = [i for i, op in enumerate(ops) if op.grasp.close is not None]
    if rolled:
        normals = np.zeros((T, 3))
        for i in rolled:  # one row per rolled pick
            w = ops[i].grasp.roll_normal(sched.R[tg[i] + order, names[ops[i].obj]])
            assert w is not None
            normals[tg[i]] = w
        P.add(FrameAxisNormal(chain, chain.gripper, normals=normals), tg[rolled], EQ, name="finger-roll")
    if rest_at_switches and steps > 1:
        P.add(JointState(np.arange(n)), np.concatenate([tg, tp]), EQ, order=1, name="rest")
    coll = Collisions(chain, bodies, sched, margin=margin)
    P.add(coll, allt, INEQ, name="collisions")
    return ManipulationProblem(P, chain, bodies, coll, tg, tp, steps, rcols)


def add_robot_terms(P: KOMOProblem, chain: Chain, order: int, control_scale: float = 1.0,
                    home_scale: float = 0.05) -> None:
    """The terms every manipulation problem has on the robot's joints: control cost
    (velocities or accelerations), a weak homing prior on the revolute arm joints
    (the paper's "reaching from above"), and the joint limits."""
    mcols = chain.manip_columns()
    rcols = np.setdiff1d(np.arange(chain.n), mcols)
    allt = slice(None)
    P.add(JointState(rcols), allt, SOS, order=order, scale=control_scale, name="control")
    arm = np.array([c for c in rcols if chain.rot[c] and chain.joints[_joint_of(chain, c)].type == "revolute"])
    if arm.size and home_scale > 0:
        P.add(JointState(arm), allt, SOS, scale=home_scale, target=chain.home[arm], name="home")
    lo, hi = chain.limits[rcols, 0], chain.limits[rcols, 1]
    fin = np.isfinite(lo) & np.isfinite(hi)
    P.add(JointLimits(rcols[fin], lo[fin], hi[fin]), allt, INEQ, name="limits")


def _joint_of(chain: Chain, col: int) -> int:
    for i, j in enumerate(chain.joints):
        if j.offset <= col < j.offset + j.dofs:
            return i
    raise IndexError(col)


def interpolate_keyframes(keyframes: np.ndarray, start: np.ndarray, steps: int) -> np.ndarray:
    """Full-path initialization: per phase, a linear blend from the previous keyframe
    (the start for the first) to the phase's keyframe (paper section 4.2)."""
    K = np.asarray(keyframes, float)
    prev = np.vstack([np.asarray(start, float)[None], K[:-1]])
    s = (np.arange(1, steps + 1) / steps)[None, :, None]
    X = prev[:, None, :] + s * (K - prev)[:, None, :]
    return X.reshape(-1, K.shape[1])


def keyframe_guess(chain: Chain, bodies: list[Body], ops: list[PickPlace], start: np.ndarray,
                   grasp_offset: float = 0.0) -> np.ndarray:
    """A collision-aware-enough initialization of the 2M keyframes, no optimization.

    For robots that start with a planar base and a vertical lift (the default
    robot): keep the arm in its home posture (which approaches from above),
    drive the base so that the gripper sits ``grasp_offset`` above the object's top face
    centre, and use one base heading per manipulation (pick -> place direction)
    so the in-hand grasp pose m can stay constant. Other robots (an arm on a
    table): each keyframe by inverse kinematics of the same grasp from ``start``
    and, where that misses, from more seeds (:func:`hybrid.motion.ik.ik_guess`).
    Returns (2M, n).
    """
    from hybrid.world.rotations import matrix_to_rotvec, rot_z

    M = len(ops)
    X = np.repeat(np.asarray(start, float)[None], 2 * M, axis=0)
    j0, j1 = chain.joints[0], chain.joints[1] if len(chain.joints) > 1 else None
    planar_lift = j0.type == "planar" and j1 is not None and j1.type == "prismatic" and np.allclose(j1.axis, [0, 0, 1])
    if not planar_lift or any(not op.grasp.is_top for op in ops):  # the home posture reaches from above only
        from hybrid.motion.ik import ik_guess

        return ik_guess(chain, bodies, ops, X, grasp_offset) if M else X
    assert j1 is not None
    names = {b.name: i for i, b in enumerate(bodies)}
    ref = np.asarray(start, float).copy()
    ref[j0.offset: j0.offset + 3] = 0.0
    ref[j1.offset] = 0.0
    mc = chain.manip_columns()
    ref[mc] = 0.0
    K = chain.fk(ref[None])
    g = chain.index[chain.gripper]
    off = K.p[0, g]  # gripper position with the base at the origin, heading +x, lift 0
    Rg0 = K.R[0, g]
    for i, op in enumerate(ops):
        b = bodies[names[op.obj]]
        a, c = b.p[:2], np.asarray(op.p, float)[:2]
        h = float(np.arctan2(*(c - a)[::-1])) if np.linalg.norm(c - a) > 1e-9 else 0.0
        Rz = rot_z(np.asarray(h))
        for r, (R_o, p_o) in enumerate(((b.R, b.p), (op.R, op.p))):
            tgt = np.asarray(p_o, float) + np.array([0.0, 0.0, b.half[2] + grasp_offset
                                                     - float(getattr(chain, "grasp_depth", 0.0))])
            x = X[2 * i + r]
            x[j0.offset: j0.offset + 2] = tgt[:2] - (Rz @ off)[:2]
            x[j0.offset + 2] = h
            x[j1.offset] = tgt[2] - off[2]
            Rg = Rz @ Rg0
            pg = np.array([*(tgt[:2]), tgt[2]])
            x[mc[:3]] = Rg.T @ (np.asarray(p_o, float) - pg)
            x[mc[3:]] = matrix_to_rotvec(Rg.T @ np.asarray(R_o, float))
    return X
