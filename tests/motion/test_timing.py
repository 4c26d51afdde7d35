"""Time stamps of a path (hybrid.motion.timing): time-optimal where the optimum is
known in closed form, within the drive limits everywhere, consistent with the
positions they time, and carried by a planned path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybrid.motion.timing import DWELL_S, dof_names, parametrize

pytest.importorskip("toppra")

ROOT = Path(__file__).resolve().parents[2]


def _bang_bang(L: float, v: float, a: float) -> float:
    """Shortest rest-to-rest time over distance L with |qd| <= v, |qdd| <= a."""
    return 2 * np.sqrt(L / a) if L < v * v / a else L / v + v / a


@pytest.mark.parametrize("L", [0.1, 0.25, 1.0, 3.0])
def test_straight_line_is_time_optimal(L):
    q = np.linspace(0.0, L, 21)[:, None]
    tm = parametrize(q, [20], np.array([0.5]), np.array([1.0]))
    assert tm.t[-1] == pytest.approx(_bang_bang(L, 0.5, 1.0), rel=1e-3)
    assert np.all(np.diff(tm.t) > 0)
    assert tm.qd[0, 0] == pytest.approx(0.0, abs=1e-9) and tm.qd[-1, 0] == pytest.approx(0.0, abs=1e-9)


def test_slowest_joint_sets_the_pace():
    """Two joints moving together: the one with the tighter limit decides the time."""
    q = np.linspace(0.0, 1.0, 31)[:, None] * np.array([[1.0, 2.0]])
    tm = parametrize(q, [30], np.array([1.0, 0.5]), np.array([4.0, 4.0]))
    assert tm.t[-1] == pytest.approx(_bang_bang(2.0, 0.5, 4.0), rel=1e-3)


def test_limits_hold_and_velocities_integrate_to_the_positions():
    rng = np.random.default_rng(3)
    # two smooth phases, each rest to rest (the shape of a level-3 path)
    s = np.linspace(0, 1, 41)[:, None]
    a, b, c = rng.normal(size=(3, 4))
    q = np.vstack([a + (b - a) * (3 * s**2 - 2 * s**3), (b + (c - b) * (3 * s**2 - 2 * s**3))[1:]])
    vmax, amax = np.array([0.8, 1.0, 0.5, 1.2]), np.array([2.0, 1.5, 3.0, 2.5])
    tm = parametrize(q, [40, 40], vmax, amax)
    assert np.all(np.diff(tm.t) > 0)
    assert np.all(np.abs(tm.qd) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(tm.qdd) <= amax * (1 + 1e-6))
    # at rest where phases meet
    np.testing.assert_allclose(tm.qd[[0, 40, 80]], 0.0, atol=1e-8)
    # the trapezoid of the velocities over the stamps recovers the displacement
    dt = np.diff(tm.t)[:, None]
    np.testing.assert_allclose(0.5 * (tm.qd[1:] + tm.qd[:-1]) * dt, np.diff(q, axis=0), atol=2e-3)
    # time-optimal: some joint is at a limit on every interval (up to the grid)
    at_v = np.abs(tm.qd) >= 0.97 * vmax
    at_a = np.abs(tm.qdd) >= 0.97 * amax
    assert (at_v | at_a).any(axis=1).mean() > 0.8


def test_repeated_waypoints_are_dwells():
    q = np.r_[np.zeros(3), np.linspace(0, 1, 11), np.ones(2)][:, None]
    tm = parametrize(q, [len(q) - 1], np.array([1.0]), np.array([1.0]))
    dt = np.diff(tm.t)
    assert np.all(dt > 0)
    np.testing.assert_allclose(dt[:2], DWELL_S)
    np.testing.assert_allclose(dt[-2:], DWELL_S)
    assert tm.t[-1] == pytest.approx(_bang_bang(1.0, 1.0, 1.0) + 4 * DWELL_S, rel=1e-3)


def test_bad_arguments():
    q = np.zeros((3, 2))
    with pytest.raises(ValueError, match="phase_steps"):
        parametrize(q, [1], np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="positive"):
        parametrize(q, [2], np.array([1.0, 0.0]), np.ones(2))


def test_planned_path_is_timed_within_the_robot_limits():
    from hybrid.api import load, plan

    problem = load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-6-s0.pddl",
                   scene=ROOT / "geometry/tower-6-s0.yaml")
    # 100 rollouts: the path and its timing are under test, not how long MCTS searches
    sol = plan(problem, levels="path", time_limit=20, seed=0, search_options=["rollouts=100"])
    p = sol.path
    assert p is not None and p.feasible and p.times is not None
    T = len(p.q)
    assert p.times.shape == (T,) and np.all(np.diff(p.times) > 0)
    assert len(p.dof_names) == p.q.shape[1]
    assert [p.dof_names[c] for c in p.robot_dofs][:4] == ["base/x", "base/y", "base/yaw", "lift"]
    assert not any(p.dof_names[c].startswith("manip") for c in p.robot_dofs)
    limits = [j.speed_limits() for j in problem.scene.robot.joints if j.dofs]
    vmax = np.concatenate([v for v, _ in limits])
    amax = np.concatenate([a for _, a in limits])
    assert p.velocities.shape == (T, len(vmax))
    assert np.all(np.abs(p.velocities) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(p.accelerations) <= amax * (1 + 1e-6))
    # the average speed between stamps never exceeds a limit either
    dq = np.diff(p.q[:, p.robot_dofs], axis=0) / np.diff(p.times)[:, None]
    assert np.all(np.abs(dq) <= vmax * 1.02)


def test_dof_names_follow_the_joint_types():
    class J:
        def __init__(self, name, type, dofs):
            self.name, self.type, self.dofs = name, type, dofs

    names = dof_names([J("base", "planar", 3), J("hand", "fixed", 0), J("elbow", "revolute", 1),
                       J("manip", "free", 6)])
    assert names == ["base/x", "base/y", "base/yaw", "elbow", "manip/x", "manip/y", "manip/z",
                     "manip/rx", "manip/ry", "manip/rz"]
