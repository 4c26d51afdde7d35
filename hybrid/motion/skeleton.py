"""Levels 2 and 3 for a symbolic skeleton: keyframes and the full path (paper 4.2).

The bridge between the symbolic side and :mod:`hybrid.motion.manip`: it reads
the skeleton's pick-and-place structure from the *kinematic structures* of
successive states (the movable/support extension), not from action names, so
any domain that declares a grasp and a support relation works — a pick is the
step where an object becomes held, a place the step where it stops being held
and gains supporters. Each object's placement is the level-1 end pose when it
is manipulated for the last time (the paper's place equality), else its pose
before it was picked.

``keyframes`` solves one slice per phase (order 1) for an end state that passes
the static stability check; ``path`` solves each phase between two keyframes on its
own (:mod:`hybrid.motion.phases`), ``steps`` slices each (order 2).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hybrid.komo.collisions import Body, object_bodies
from hybrid.komo.front import SolveOptions, solve
from hybrid.komo.kin import MANIP, Chain
from hybrid.lgp.backend import EndStateResult, KeyframesResult, PathResult
from hybrid.motion.grasps import Grasp, assignments, candidates, infer
from hybrid.motion.manip import (
    KEYFRAME_OPTIONS,
    KOMO_OPTIONS,
    PickPlace,
    build,
    build_schedule,
    keyframe_guess,
)
from hybrid.motion.timing import dof_names, robot_timing
from hybrid.world.rotations import matrices_to_quats, matrix_to_quat, quat_to_matrix

PATH_STEPS = 20
MAX_PATH_STEPS = 80  # refinement stops doubling the time grid here
PATH_MARGIN = 0.02  # m: collision margin of the full path (0.04 made tower-12 infeasible)
CLEARANCE = 0.05  # m: vertical lift after a grasp and descent before a place
OPTIONS = KOMO_OPTIONS  # tuned for pick-and-place by the KOMO bench


@dataclass
class SkeletonMotion:
    """What levels 2 and 3 share for one skeleton."""

    chain: Chain
    bodies: list[Body]
    ops: list[PickPlace]
    start: np.ndarray


def _chain(scene: Any) -> Chain:
    return Chain.from_robot(scene.robot)


def bodies_from_scene(scene: Any) -> list[Body]:
    out = []
    for name in sorted(scene.objects, key=lambda n: (not scene.objects[n].fixed, n)):
        out.extend(object_bodies(scene.objects[name]))  # a bin: its floor and walls
    return out


def manipulations(task: Any, skeleton: Sequence[int], final_poses: dict[str, np.ndarray],
                  scene: Any) -> list[PickPlace]:
    """Pick-and-place operations of a skeleton, read from kinematic switches."""
    s = task.init
    ks = task.kinematics(s)
    picked: dict[str, str] = {}
    ops: list[PickPlace] = []
    last_place: dict[str, int] = {}
    events = []
    for k, a in enumerate(skeleton):
        s2 = task.successor(s, a)
        k2 = task.kinematics(s2)
        if k2.held is not None and ks.held != k2.held:
            sup = ks.supporters(k2.held)
            picked[k2.held] = sup[0] if sup else ""
        if ks.held is not None and k2.held != ks.held:
            obj = ks.held
            events.append((obj, picked.pop(obj, ""), k2.supporters(obj)))
            last_place[obj] = len(events) - 1
        s, ks = s2, k2
    if ks.held is not None:
        raise ValueError(f"the skeleton ends with '{ks.held}' in the gripper")
    current = {n: (np.asarray(o.rotation, float), np.asarray(o.position, float)) for n, o in scene.objects.items()}
    for i, (obj, frm, sups) in enumerate(events):
        if last_place[obj] == i and obj in final_poses:
            v = np.asarray(final_poses[obj], float)
            R, p = quat_to_matrix(v[3:7]), v[:3]
        else:  # an intermediate placement (level 1 only knows final poses)
            R, p = _interim_pose(scene, current, obj, sups, final_poses)
        current[obj] = (R, p)
        place = sups if len(sups) != 1 else sups[0]
        ops.append(PickPlace(obj, frm or "", tuple(place) if isinstance(place, tuple) else place, R, p))
    return ops


def _interim_pose(scene: Any, current: dict, obj: str, sups: tuple[str, ...],
                  final: dict | None = None):
    """Where to put an object that will be moved again (level 1 only knows final
    poses): centred on a movable supporter (a block on a block); on a fixed one
    (a table), at the free spot of its top farthest from every other object's
    current and final position (so it blocks neither a stack nor a later place)."""
    o = scene.objects[obj]
    half_h = 0.5 * o.height
    if sups and all(not scene.objects[x].fixed for x in sups):
        Rs, _ = current[sups[0]]
        top = max(current[x][1][2] + 0.5 * scene.objects[x].height for x in sups)
        xy = np.mean([current[x][1][:2] for x in sups], axis=0)
        return Rs.copy(), np.array([xy[0], xy[1], top + half_h])
    if not sups:
        return current[obj]
    t = scene.objects[sups[0]]
    hx, hy = t.half_xy
    r = o.radius
    gx = np.linspace(-max(hx - r, 0.0), max(hx - r, 0.0), 15)
    gy = np.linspace(-max(hy - r, 0.0), max(hy - r, 0.0), 15)
    G = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2) @ np.asarray(t.rotation)[:2, :2].T + t.position[:2]
    others = [current[n][1][:2] for n in current if n != obj and not scene.objects[n].fixed]
    others += [np.asarray(v)[:2] for n, v in (final or {}).items()
               if n != obj and n in scene.objects and not scene.objects[n].fixed]
    z = t.top_z + half_h
    blocked = _blocked(scene, obj, sups[0], G, z)
    if others:
        d = np.linalg.norm(G[:, None, :] - np.array(others)[None], axis=2).min(axis=1)
        score = d - 1e-3 * np.linalg.norm(G - current[obj][1][:2], axis=1) - 1e3 * blocked
        xy = G[int(np.argmax(score))]
    else:
        xy = current[obj][1][:2] if not blocked.all() else G[int(np.argmin(blocked))]
    return np.asarray(o.rotation, float), np.array([xy[0], xy[1], z])


def _blocked(scene: Any, obj: str, support: str, G: np.ndarray, z: float, clearance: float = 0.05) -> np.ndarray:
    """Per candidate spot (x, y) of ``obj`` at height ``z``: whether a fixed object
    other than its support (a wall, a shelf post) comes within ``clearance`` of it
    (separating-axis lower bound): an interim place must leave the hand room."""
    from hybrid.komo.collisions import _sat_lower_bound

    o = scene.objects[obj]
    fixed = [n for n, x in scene.objects.items() if x.fixed and n not in (obj, support)]
    out = np.zeros(len(G), bool)
    if not fixed:
        return out
    P = np.c_[G, np.full(len(G), z)]
    h = np.array([o.size[0] / 2, o.size[1] / 2, o.height / 2]) if o.shape == "box" else \
        np.array([o.radius, o.radius, o.height / 2])
    R1 = np.broadcast_to(np.asarray(o.rotation, float), (len(G), 3, 3))
    for n in fixed:
        f = scene.objects[n]
        hf = np.array([f.size[0] / 2, f.size[1] / 2, f.height / 2]) if f.shape == "box" else \
            np.array([f.radius, f.radius, f.height / 2])
        lb = _sat_lower_bound(R1, P, np.broadcast_to(h, (len(G), 3)),
                              np.broadcast_to(np.asarray(f.rotation, float), (len(G), 3, 3)),
                              np.broadcast_to(np.asarray(f.position, float), (len(G), 3)),
                              np.broadcast_to(hf, (len(G), 3)))
        out |= lb < clearance
    return out


def _motion(task: Any, scene: Any, skeleton: Sequence[int], final_poses: dict[str, np.ndarray]) -> SkeletonMotion:
    chain = _chain(scene)
    return SkeletonMotion(chain, bodies_from_scene(scene), manipulations(task, skeleton, final_poses, scene),
                          chain.home.copy())


def keyframes(task: Any, scene: Any, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
    """Level 2, for an end state that stands: level 1's stability block models a
    board on two posts as a capsule and leaves shared boards out, so a few of its
    optima fail the static check of the whole stack that the validator makes; such
    an end state is refused here (no motion is built for a tower that would fall)
    and the next candidate is tried."""
    from hybrid.validation import check_configuration

    t0 = time.perf_counter()
    if end.poses:
        why, _ = check_configuration(scene, end.poses)
        if why:
            return KeyframesResult(feasible=False, cost=0.0, time_s=time.perf_counter() - t0,
                                   status=f"end state fails the static check: {why[0]}",
                                   final_poses=dict(end.poses))
    m = _motion(task, scene, skeleton, end.poses)
    if not m.ops:
        return KeyframesResult(feasible=True, cost=0.0, q=m.start[None], status="no manipulation",
                               time_s=time.perf_counter() - t0)
    choices = grasp_choices(m, scene)
    none = [op.obj for op, c in zip(m.ops, choices) if not c]
    if none:
        width = getattr(m.chain, "grasp_width", None)
        return KeyframesResult(feasible=False, cost=0.0, time_s=time.perf_counter() - t0,
                               status=f"no grasp of {', '.join(sorted(set(none)))} fits between the fingers "
                                      f"(opening {width} m)", final_poses=dict(end.poses))
    tries = assignments(natural_rolls(m, choices))
    iterations = evaluations = 0
    first: list[str] | None = None
    for i, gs in enumerate(tries):  # the first assignment of grasps whose keyframes are feasible
        m.ops = [replace(op, grasp=g) for op, g in zip(m.ops, gs)]
        mp = build(m.chain, m.bodies, m.ops, m.start, steps=1, order=1,
                   x_init=keyframe_guess(m.chain, m.bodies, m.ops, m.start))
        nlp = mp.problem.nlp()
        res = solve(nlp, options=SolveOptions(al=KEYFRAME_OPTIONS))
        iterations += res.iterations
        evaluations += res.evaluations
        if res.feasible:
            break
        if i == 0:
            from hybrid.motion.diagnose import violations

            first = violations(nlp, res.x) or None
    status = res.status
    if first is not None and not res.feasible:  # what stays violated, in words, for the assignment tried first
        status += f"; violated with {', '.join(g.label for g in tries[0])}: {', '.join(first)}"
    if len(tries) > 1 or any(not g.is_top or g.close is not None for g in gs):
        status += f"; grasps {', '.join(g.label for g in gs)} (assignment {i + 1} of {len(tries)})"
    X = res.x.reshape(mp.problem.T, m.chain.n)
    sc = mp.collisions.schedule
    return KeyframesResult(feasible=res.feasible, cost=res.sos, max_eq=res.max_eq, max_ineq=res.max_ineq,
                           time_s=time.perf_counter() - t0, iterations=iterations,
                           evaluations=evaluations, status=status, q=X,
                           poses=_slice_poses(m, X, sc.holder[sc.k:], sc.R[sc.k:], sc.p[sc.k:]),
                           final_poses=dict(end.poses),
                           history=list(res.history))


def path(task: Any, scene: Any, skeleton: Sequence[int], kf: KeyframesResult,
         steps: int = PATH_STEPS, deadline: float | None = None,
         solve_one: Any = None) -> PathResult:
    """Level 3 per phase between the fixed keyframes (:mod:`hybrid.motion.phases`):
    each phase solved and retried on its own; the path is feasible when every phase is."""
    from hybrid.motion.phases import PhaseSettings, solve_phases

    t0 = time.perf_counter()
    final = kf.final_poses or (kf.poses[-1] if kf.poses else {})
    m = _motion(task, scene, skeleton, final)
    names = [j.name for j in m.chain.joints]
    if not m.ops:
        return PathResult(feasible=True, cost=0.0, q=m.start[None], steps_per_phase=steps,
                          status="no manipulation", time_s=time.perf_counter() - t0,
                          held=[None], joint_names=names, poses=_rest_poses(m),
                          **_timed(m, scene, m.start[None], []))
    K = np.asarray(kf.q, float)
    m.ops = read_grasps(m, scene, K)
    settings = PhaseSettings(steps=steps, max_steps=MAX_PATH_STEPS, margin=PATH_MARGIN, clearance=CLEARANCE,
                             options=OPTIONS)
    res = solve_phases(m.chain, m.bodies, m.ops, K, m.start, settings, deadline=deadline, solve_one=solve_one)
    start = m.start.copy()
    mc = m.chain.manip_columns()
    start[mc] = K[0, mc]
    X = np.vstack([start[None]] + [r.q for r in res])
    holder = np.concatenate([[-1]] + [r.holder for r in res])
    Rr = np.concatenate([np.array([b.R for b in m.bodies])[None]] + [r.R for r in res])
    pr = np.concatenate([np.array([b.p for b in m.bodies])[None]] + [r.p for r in res])
    failed = [r for r in res if not r.feasible]
    feasible = not failed
    if feasible:
        status = "feasible"
        unsmoothed = sum(r.status.startswith("feasible (unsmoothed") for r in res)
        retried = sum(len(r.attempts) > 1 for r in res)
        if retried:
            status += f"; {retried} phase(s) retried"
        if unsmoothed:
            status += f", {unsmoothed} unsmoothed"
    else:
        f = failed[0]
        status = f"{len(failed)} of {len(res)} phases infeasible; first: phase {f.index} ({f.status})"
    steps_list = [r.steps for r in res]
    timed = _timed(m, scene, X, steps_list)
    if timed["times"] is None:
        status += "; untimed (TOPP-RA found no parametrization)"
    return PathResult(
        feasible=feasible, cost=float(sum(r.sos for r in res)),
        max_eq=float(max(r.max_eq for r in res)), max_ineq=float(max(r.max_ineq for r in res)),
        time_s=time.perf_counter() - t0, iterations=int(sum(r.iterations for r in res)),
        evaluations=int(sum(r.evaluations for r in res)), status=status, q=X,
        steps_per_phase=max(steps_list), poses=_slice_poses(m, X, holder, Rr, pr),
        held=[None if h < 0 else m.bodies[h].name for h in holder], joint_names=names,
        phase_steps=steps_list,
        history=[{**h, "phase": r.index} for r in res for h in r.history],
        phases=[{"phase": r.index, "feasible": r.feasible, "steps": r.steps, "attempts": list(r.attempts),
                 "time_s": r.time_s, "object": m.ops[r.index // 2].obj,
                 "grasp": m.ops[r.index // 2].grasp.name,
                 **({"close": m.ops[r.index // 2].grasp.close} if m.ops[r.index // 2].grasp.close else {})}
                for r in res],
        **timed)


def grasp_choices(m: SkeletonMotion, scene: Any) -> list[list[Grasp]]:
    """Per pick, the grasps to try in order (hybrid.motion.grasps), from where every
    object is when it is picked."""
    M = len(m.ops)
    if M == 0:
        return []
    sched = build_schedule(m.bodies, m.ops, 2 * M, 0, 1)
    names = {b.name: i for i, b in enumerate(m.bodies)}
    half = np.array([b.half for b in m.bodies])
    base = m.chain.fk(m.start[None]).p[0, 0]  # the robot's root frame at the start
    width = getattr(m.chain, "grasp_width", None)
    return [candidates(scene.objects[op.obj].grasps, sched.p[2 * i], sched.R[2 * i], half, names[op.obj], base,
                       m.bodies[names[op.obj]].shape, width)
            for i, op in enumerate(m.ops)]


def natural_rolls(m: SkeletonMotion, choices: list[list[Grasp]]) -> list[list[Grasp]]:
    """Each pick's rolls of one grasp reordered so that the one nearest the hand's
    roll in a free-roll warm start comes first (a cube's two rolls are 90 degrees
    apart: the near one is a small turn of the wrist, the far one may need the last
    joint beyond its limit); grasps keep their order. Why a guess and not a rule:
    the hand's natural roll depends on the arm, its mount and where the object is."""
    if not any(g.close is not None for c in choices for g in c):
        return choices
    first = [replace(op, grasp=Grasp(c[0].name) if c else op.grasp) for op, c in zip(m.ops, choices)]
    X = keyframe_guess(m.chain, m.bodies, first, m.start)
    K = m.chain.fk(X[0::2])
    y = K.R[:, m.chain.index[m.chain.gripper], :, 1]
    sched = build_schedule(m.bodies, m.ops, 2 * len(m.ops), 0, 1)
    names = {b.name: i for i, b in enumerate(m.bodies)}
    out = []
    for i, (op, c) in enumerate(zip(m.ops, choices)):
        R = sched.R[2 * i, names[op.obj]]
        def off(g: Grasp, R: np.ndarray = R, y: np.ndarray = y[i]) -> float:
            w = g.roll_normal(R)
            return 0.0 if w is None else abs(float(w @ y))
        order = {g.name: k for k, g in reversed(list(enumerate(c)))}  # a grasp's first place
        out.append(sorted(c, key=lambda g: (order[g.name], off(g))))
    return out


def read_grasps(m: SkeletonMotion, scene: Any, K: np.ndarray) -> list[PickPlace]:
    """The ops with the grasp each pick's keyframe used: the allowed grasp whose
    approach is nearest the gripper's z axis there and whose roll its closing axis
    (level 3 follows level 2's choice)."""
    choices = grasp_choices(m, scene)
    if all(len(c) == 1 for c in choices):
        return [replace(op, grasp=c[0]) for op, c in zip(m.ops, choices)]
    M = len(m.ops)
    sched = build_schedule(m.bodies, m.ops, 2 * M, 0, 1)
    names = {b.name: i for i, b in enumerate(m.bodies)}
    Kf = m.chain.fk(np.asarray(K, float)[0::2])
    Rg = Kf.R[:, m.chain.index[m.chain.gripper]]
    return [replace(op, grasp=infer(Rg[i, :, 2], sched.R[2 * i, names[op.obj]], c, y_world=Rg[i, :, 1]))
            for i, (op, c) in enumerate(zip(m.ops, choices))]


def _timed(m: SkeletonMotion, scene: Any, X: np.ndarray, phase_steps: list[int]) -> dict[str, Any]:
    """The PathResult fields that time the path for the robot (hybrid.motion.timing)."""
    cols, tm = None, None
    try:
        cols, tm = robot_timing(m.chain, scene.robot, X, phase_steps)
    except RuntimeError:  # limits that no parametrization satisfies: the path stays, untimed
        pass
    labels = {j.name: j.dof_label for j in scene.robot.joints if j.dof_label}
    return {"dof_names": dof_names(m.chain.joints, labels),
            "robot_dofs": [] if cols is None else [int(c) for c in cols],
            "times": None if tm is None else tm.t,
            "velocities": None if tm is None else tm.qd,
            "accelerations": None if tm is None else tm.qdd}


def _rest_poses(m: SkeletonMotion) -> list[dict[str, np.ndarray]]:
    return [{b.name: np.r_[(b.object_pose or (b.R, b.p))[1], matrix_to_quat((b.object_pose or (b.R, b.p))[0])]
             for b in m.bodies if not b.part_of}]


def _slice_poses(m: SkeletonMotion, X: np.ndarray, holder: np.ndarray, R: np.ndarray,
                 p: np.ndarray) -> list[dict[str, np.ndarray]]:
    """World poses (x, y, z, qw, qx, qy, qz) of every object and robot frame per row."""
    K = m.chain.fk(X)
    f = m.chain.index[MANIP]
    T = X.shape[0]
    frames = [(j, name) for j, name in enumerate(m.chain.names) if name != MANIP]
    idx = [j for j, _ in frames]
    Pf = np.concatenate([K.p[:, idx], matrices_to_quats(K.R[:, idx])], axis=2)  # (T, F, 7)
    Po = np.concatenate([p, matrices_to_quats(R)], axis=2)  # (T, O, 7)
    hb = np.flatnonzero(holder >= 0)
    Po[hb, holder[hb]] = np.concatenate([K.p[hb, f], matrices_to_quats(K.R[hb, f])], axis=1)
    for i, b in enumerate(m.bodies):  # a container's floor body: report the container's pose
        if b.object_pose is not None:
            Po[:, i] = np.r_[b.object_pose[1], matrix_to_quat(b.object_pose[0])]
    keep = [i for i, b in enumerate(m.bodies) if not b.part_of]  # walls are not objects
    keys = [f"robot/{name}" for _, name in frames] + [m.bodies[i].name for i in keep]
    V = np.concatenate([Pf, Po[:, keep]], axis=1)
    return [dict(zip(keys, V[t])) for t in range(T)]
