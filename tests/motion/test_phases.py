"""Level 3 per phase (hybrid.motion.phases) on the bundled 6-object tower."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.motion import phases
from hybrid.world.rotations import matrices_to_quats, matrix_to_quat, rotvec_to_matrix

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


@pytest.fixture(scope="module")
def planned():
    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    sol = hybrid.plan(problem, search="mcts", seed=0, levels="keyframes")
    assert sol.keyframes is not None and sol.keyframes.feasible
    return problem, sol


def _path(problem, sol, **kw):
    problem.backend()
    from hybrid.motion.skeleton import path

    return path(problem.task, problem.scene, sol.skeleton, sol.keyframes, **kw)


def test_the_path_is_feasible_validated_and_rests_at_every_keyframe(planned):
    problem, sol = planned
    p = _path(problem, sol)
    assert p.feasible, p.status
    assert len(p.phases) == 2 * len(sol.skeleton) // 2
    assert p.q.shape[0] == 1 + sum(p.phase_steps) == len(p.poses) == len(p.held)
    # each phase ends at rest on its keyframe (rows ending the phases are keyframes)
    ends = np.cumsum(p.phase_steps)
    K = np.asarray(sol.keyframes.q)
    rcols = slice(0, problem.scene.robot.n)
    assert np.allclose(p.q[ends][:, rcols], K[:, rcols], atol=1e-3)
    assert np.allclose(p.q[ends - 1][:, rcols], K[:, rcols], atol=1e-3)
    sol = replace(sol, path=p, levels_run=("end", "keyframes", "path"))
    check = hybrid.validate(DOMAIN, PROBLEM, sol.to_json(), scene=SCENE)
    assert check.valid, check.reasons
    assert check.checks["path"]["pairs_checked"] > 0


def test_a_failing_phase_is_retried_alone_and_the_rest_is_kept(planned, monkeypatch):
    """The first KOMO solve of phase 3 is made to fail (a blocked segment): only that
    phase is solved again, every other phase is the one of the unblocked run."""
    problem, sol = planned
    clean = _path(problem, sol)
    real = phases.solve
    calls = {"n": 0, "blocked": 0}
    blocked_a = np.asarray(sol.keyframes.q)[2]  # phase 3 starts at keyframe 2

    def blocking(nlp, options=None):
        calls["n"] += 1
        res = real(nlp, options=options)
        prefix = nlp.problem.prefix[0]
        rc = slice(0, problem.scene.robot.n)
        if calls["blocked"] == 0 and np.allclose(prefix[rc], blocked_a[rc]):
            calls["blocked"] += 1
            return replace(res, feasible=False, status="infeasible (blocked by the test)")
        return res

    monkeypatch.setattr(phases, "solve", blocking)
    p = _path(problem, sol)
    assert calls["blocked"] == 1
    assert p.feasible, p.status
    tries = [len(ph["attempts"]) for ph in p.phases]
    assert tries[3] >= 2 and "blocked" in p.phases[3]["attempts"][0]
    assert all(t == 1 for i, t in enumerate(tries) if i != 3), tries
    assert calls["n"] == len(p.phases) + tries[3] - 1  # nothing else was solved again
    ends = np.r_[0, np.cumsum(p.phase_steps)] + 1
    cends = np.r_[0, np.cumsum(clean.phase_steps)] + 1
    for i in range(len(p.phases)):
        if i != 3:
            assert np.array_equal(p.q[ends[i]:ends[i + 1]], clean.q[cends[i]:cends[i + 1]])


def test_a_phase_that_cannot_be_solved_makes_the_path_infeasible(planned, monkeypatch):
    problem, sol = planned
    real = phases.solve
    monkeypatch.setattr(phases, "solve", lambda nlp, options=None: replace(
        real(nlp, options=options), feasible=False, status="infeasible (test)"))
    monkeypatch.setattr(phases, "_raw_if_clear", lambda *a, **k: None)
    p = _path(problem, sol)
    assert not p.feasible
    assert "phases infeasible" in p.status


def test_same_seed_same_plan_and_path():
    runs = []
    for _ in range(2):
        problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
        runs.append(hybrid.plan(problem, search="mcts", seed=3))
    a, b = runs
    assert a.plan == b.plan and a.feasible and b.feasible
    assert np.array_equal(np.asarray(a.path.q), np.asarray(b.path.q))
    assert a.path.held == b.path.held


def test_lift_traverse_lower_goes_straight_up_across_and_down(planned):
    problem, sol = planned
    from hybrid.motion import skeleton as sk

    m = sk._motion(problem.task, problem.scene, sol.skeleton, sol.keyframes.final_poses)
    spec = phases.phase_specs(sol.keyframes.q, m.start)[1]  # the first carry
    pp = phases.build_phase(m.chain, m.bodies, m.ops, spec, 20, None, 0.02, 0.05)
    X = phases.lift_traverse_lower(m.chain, pp.collisions, spec.a, spec.b, 20)
    lc = phases.lift_column(m.chain)
    assert X.shape == (20, m.chain.n) and np.allclose(X[-1], spec.b) and np.allclose(X[-2], spec.b)
    top = max(float(X[:, lc].max()), spec.a[lc], spec.b[lc])
    other = np.setdiff1d(np.arange(problem.scene.robot.n), [lc])  # base and arm joints
    moving = np.abs(np.diff(np.vstack([spec.a, X])[:, other], axis=0)).max(axis=1) > 1e-12
    # base and arm move only at the traverse height
    assert np.all(np.isclose(X[moving, lc], top) | np.isclose(np.vstack([spec.a, X])[:-1][moving, lc], top))
    assert (phases.lowest_point(pp.collisions, X[X[:, lc] >= top - 1e-9], np.arange(20)[X[:, lc] >= top - 1e-9])
            > float((pp.schedule.p[2:, :, 2]).max())).all()


def test_batched_quaternions_equal_the_scalar_ones():
    rng = np.random.default_rng(1)
    Rs = np.array([rotvec_to_matrix(v) for v in rng.normal(size=(500, 3)) * 2])
    Rs = np.concatenate([Rs, [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]])
    assert np.allclose(matrices_to_quats(Rs), [matrix_to_quat(R) for R in Rs], atol=1e-15)
