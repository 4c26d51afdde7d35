"""Time stamps for a level-3 path that a robot can follow (issue 17, trajectory export).

KOMO's slices are geometric: a path of T configurations without a clock. A robot
controller needs ``time_from_start`` per waypoint and velocities that respect each
joint's velocity and acceleration limits. Every phase of a level-3 path starts and
ends at rest on a keyframe, so each phase is timed on its own, rest to rest: a
cubic spline through the phase's waypoints (chord-length parameter; not-a-knot
ends, exact on straight lines), at rest at both ends, and the time-optimal parametrization of that spline under the joint
limits by TOPP-RA (``toppra``, the field's reference implementation: Pham & Pham,
IEEE T-RO 2018). Only the robot's own joints are timed: the manipulation frame's
six columns are virtual (paper 4.2) and carry no limits.

Why per phase and not one spline through everything: a spline through a rest
point overshoots it, and a robot that must stop at a grasp would not.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

DWELL_S = 1e-3  # s between two identical waypoints: stamps must increase strictly
GRID_PER_SEGMENT = 4  # TOPP-RA grid points per waypoint interval (limits hold between waypoints too)


@dataclass(frozen=True)
class Timing:
    """Per waypoint: time from start (s), joint velocities and accelerations (robot columns)."""

    t: np.ndarray  # (T,)
    qd: np.ndarray  # (T, n)
    qdd: np.ndarray  # (T, n)


def parametrize(q: np.ndarray, phase_steps: Sequence[int], vmax: np.ndarray, amax: np.ndarray) -> Timing:
    """Time a path whose row 0 is the start and then ``phase_steps[i]`` rows per phase.

    ``q`` holds only the columns to time (the robot's joints), ``vmax``/``amax`` one
    positive limit per column. Each phase is timed from the last row of the previous
    phase (where the robot is at rest) to its own last row.
    """
    q = np.asarray(q, float)
    T, n = q.shape
    vmax = np.broadcast_to(np.asarray(vmax, float), (n,))
    amax = np.broadcast_to(np.asarray(amax, float), (n,))
    if np.any(~(vmax > 0)) or np.any(~(amax > 0)):
        raise ValueError("joint velocity and acceleration limits must be positive")
    bounds = np.cumsum([0, *phase_steps])
    if bounds[-1] != T - 1:
        raise ValueError(f"phase_steps sum to {bounds[-1]}, the path has {T - 1} rows after the start")
    t = np.zeros(T)
    qd = np.zeros((T, n))
    qdd = np.zeros((T, n))
    for a, b in itertools.pairwise(bounds):
        dt, qd[a:b + 1], qdd[a:b + 1] = _phase(q[a:b + 1], vmax, amax)
        t[a + 1:b + 1] = t[a] + np.cumsum(dt)
    return Timing(t, qd, qdd)


def _phase(w: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One rest-to-rest phase: per interval its duration, per waypoint qd and qdd."""
    n_w, n = w.shape
    chord = np.linalg.norm(np.diff(w, axis=0), axis=1)
    moving = chord > 1e-9
    dt = np.full(n_w - 1, DWELL_S)
    qd = np.zeros((n_w, n))
    qdd = np.zeros((n_w, n))
    if not moving.any():
        return dt, qd, qdd
    # the spline runs through the distinct waypoints; a repeated one is a dwell
    keep = np.r_[True, moving]
    s = np.r_[0.0, np.cumsum(chord[moving])]
    s /= s[-1]
    qds, qdds, ts = _topp(w[keep], s, vmax, amax)
    idx = np.cumsum(keep) - 1  # waypoint -> its distinct knot
    qd[:] = qds[idx]
    qdd[:] = qdds[idx]
    dt[moving] = np.diff(ts)
    return dt, qd, qdd


def _topp(w: np.ndarray, s: np.ndarray, vmax: np.ndarray, amax: np.ndarray):
    """TOPP-RA on the not-a-knot cubic spline through ``w`` at parameters ``s``.

    Returns, at the knots: velocities, accelerations and times."""
    import toppra  # lazy: it pulls in matplotlib.pyplot (~1.5 s)
    import toppra.algorithm
    import toppra.constraint

    path = toppra.SplineInterpolator(s, w, bc_type="not-a-knot")
    vlim = np.stack([-vmax, vmax], axis=1)
    alim = np.stack([-amax, amax], axis=1)
    grid = np.interp(np.arange((len(s) - 1) * GRID_PER_SEGMENT + 1) / GRID_PER_SEGMENT, np.arange(len(s)), s)
    constraints = [toppra.constraint.JointVelocityConstraint(vlim),
                   toppra.constraint.JointAccelerationConstraint(
                       alim, discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)]
    algo = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    sdd, sd, _ = algo.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise RuntimeError("TOPP-RA found no parametrization (limits infeasible on this path)")
    sd = np.maximum(sd, 0.0)
    ds = np.diff(grid)
    # constant path acceleration on each grid interval: ds = (sd_i + sd_{i+1}) / 2 * dt
    t_grid = np.r_[0.0, np.cumsum(2.0 * ds / np.maximum(sd[:-1] + sd[1:], 1e-12))]
    k = np.arange(0, len(grid), GRID_PER_SEGMENT)
    sdd_k = np.r_[sdd, sdd[-1]][k]  # sdd has one entry per interval; the last knot takes the last
    dq, ddq = path(s, 1), path(s, 2)
    qd = dq * sd[k, None]
    qdd = ddq * sd[k, None] ** 2 + dq * sdd_k[:, None]
    return qd, qdd, t_grid[k]


_SUFFIXES = {"planar": ("x", "y", "yaw"), "free": ("x", "y", "z", "rx", "ry", "rz")}


def dof_names(joints: Sequence, labels: Mapping[str, str] | None = None) -> list[str]:
    """One name per column of q: the joint's name (or its ``labels`` entry: a URDF
    joint's own name where the frame is named after its link), or ``joint/x`` etc. for a
    joint with several DOFs (a planar base: x, y, yaw; a free joint: x, y, z and its
    rotation vector)."""
    labels = labels or {}
    out: list[str] = []
    for j in joints:
        if j.dofs == 1:
            out.append(labels.get(j.name, j.name))
        elif j.dofs:
            out += [f"{j.name}/{s}" for s in _SUFFIXES[j.type]]
    return out


def robot_timing(chain, robot, q: np.ndarray, phase_steps: Sequence[int]) -> tuple[np.ndarray, Timing]:
    """Time ``q`` (all chain columns) on the robot's joints; the virtual manipulation
    frame (a chain joint the robot file does not have) is left out.

    Returns the timed columns of q and their timing."""
    spec = {j.name: j for j in robot.joints}
    cols, vmax, amax = [], [], []
    for j in chain.joints:
        if j.name in spec and j.dofs:
            v, a = spec[j.name].speed_limits()
            cols.append(np.arange(j.offset, j.offset + j.dofs))
            vmax.append(v)
            amax.append(a)
    c = np.concatenate(cols) if cols else np.zeros(0, int)
    if not len(c):
        T = len(q)
        return c, Timing(np.arange(T) * DWELL_S, np.zeros((T, 0)), np.zeros((T, 0)))
    return c, parametrize(np.asarray(q, float)[:, c], phase_steps, np.concatenate(vmax), np.concatenate(amax))
