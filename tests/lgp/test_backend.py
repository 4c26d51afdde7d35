"""The default backend on real tower instances, and the symbolic-only backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybrid.lgp import Backend, DefaultBackend, SymbolicBackend
from hybrid.lgp.level1.solve import Level1Options
from hybrid.objectives import get_objective
from tests.objectives.helpers import check_poses

ROOT = Path(__file__).resolve().parents[2]


def _tower(name: str):
    from hybrid.symbolic import load_task
    from hybrid.world import load_scene

    pddl = ROOT / "pddl" / "tower" / f"{name}.pddl"
    scene = ROOT / "geometry" / f"{name}.yaml"
    if not pddl.exists() or not scene.exists():
        pytest.skip(f"{name} instance not in the repository")
    return load_task(ROOT / "pddl" / "tower" / "domain.pddl", pddl), load_scene(scene)


def _act(task, *names):
    return [task.action_index(n) for n in names]


def test_default_backend_caches_by_structure():
    task, scene = _tower("tower-3")
    be = DefaultBackend(task, scene, get_objective("tower"))
    assert isinstance(be, Backend)
    a = _act(task, "(pick c1 side)", "(place-post-on-table c1 target)",
             "(pick c2 side)", "(place-post-on-table c2 target)",
             "(pick b1 side)", "(place-board-on-two-posts b1 c1 c2)")
    b = a[2:4] + a[0:2] + a[4:]  # the posts in the other order: same end structure
    r1 = be.end_state(a)
    r2 = be.end_state(b)
    assert r1.feasible and not r1.cached and r2.cached
    assert r2.score == r1.score
    st = be.stats()
    assert st["end_state_solves"] == 1 and st["cache_hits"] == 1
    ks = be.structure(a)
    assert check_poses(ks, be.geometry, r1.poses) == []
    assert r1.reward == pytest.approx(10 * 3 + 0.2 * 6)
    # a shorter prefix is a different structure, with a lower reward
    r3 = be.end_state(a[:4])
    assert not r3.cached and r3.reward == pytest.approx(20.4)


def test_default_backend_rejects_inapplicable_skeleton():
    task, scene = _tower("tower-3")
    be = DefaultBackend(task, scene, get_objective("tower"))
    with pytest.raises(ValueError):
        be.end_state(_act(task, "(place-post-on-table c1 target)"))


def test_random_rollouts_give_checked_end_states():
    task, scene = _tower("tower-6-s0")
    be = DefaultBackend(task, scene, get_objective("tower"), Level1Options(warm_start=True))
    rng = np.random.default_rng(4)
    n_feasible = 0
    for _ in range(12):
        ro = task.rollout(rng, 40)
        res = be.end_state(ro.actions)
        ks = be.structure(ro.actions)
        if res.feasible:
            n_feasible += 1
            assert check_poses(ks, be.geometry, res.poses) == []
            # r - f, minus the tie-breaking action cost (1e-3 per action)
            assert res.score == pytest.approx(res.reward - res.cost - 1e-3 * len(ro.actions))
            assert res.terms["action_cost"] == pytest.approx(1e-3 * len(ro.actions))
        else:
            assert res.score == float("-inf")
    assert n_feasible >= 3


def test_symbolic_backend_scores_by_plan_cost():
    from hybrid.symbolic import load_task

    dom = ROOT / "pddl" / "blocksworld" / "domain.pddl"
    probs = sorted((ROOT / "pddl" / "blocksworld").glob("blocks-3*.pddl"))
    if not dom.exists() or not probs:
        pytest.skip("blocksworld domain not in the repository")
    task = load_task(dom, probs[0])
    be = SymbolicBackend(task)
    assert isinstance(be, Backend)
    r0 = be.end_state([])
    assert r0.feasible and (r0.score == 0.0) == task.is_goal(task.init)
    # not at the goal: penalized by the unmet goal literals, counted independently
    lits = []
    for g in task.up_problem.goals:
        lits.extend(g.args if g.is_and() else [g])
    atoms = [f"({f.fluent().name} {' '.join(str(a) for a in f.args)})".lower() for f in lits]
    expect = sum(not task.holds(task.init, a) for a in atoms)  # positive goals only here
    unmet = be.unmet_goals(task.init)
    assert unmet == expect > 0
    assert r0.score == pytest.approx(-be.goal_penalty * unmet)
    # a random walk that reaches the goal scores -(its length)
    rng = np.random.default_rng(0)
    for _ in range(200):
        ro = task.rollout(rng, 30, until_goal=True)
        if task.is_goal(ro.state):
            r = be.end_state(ro.actions)
            assert r.terms["goal"] == 1.0
            assert r.score == pytest.approx(-sum(task.action_cost(a) for a in ro.actions))
            break
    else:
        pytest.fail("no random walk reached the goal")
    k = be.keyframes(ro.actions, r)
    p = be.path(ro.actions, k)
    assert k.feasible and p.feasible and k.q.size == 0 and p.q.size == 0


def test_default_backend_runs_level2_through_komo_and_forwards_level3():
    task, scene = _tower("tower-3")
    calls = []

    def fake_path(task_, scene_, skeleton, kf):
        from hybrid.lgp.backend import PathResult

        calls.append((list(skeleton), kf))
        return PathResult(feasible=True, cost=1.0, status="stub")

    be = DefaultBackend(task, scene, get_objective("tower"), path_fn=fake_path)
    a = _act(task, "(pick c1 side)", "(place-post-on-table c1 target)")
    end = be.end_state(a)
    kf = be.keyframes(a, end)  # the real level 2 (hybrid.motion.skeleton.keyframes)
    assert kf.feasible, kf.status
    # one configuration per action (the contract's docstring says K+1 incl. x_0; KOMO gives K)
    assert kf.q.shape[0] in (len(a), len(a) + 1)
    p = be.path(a, kf)
    assert p.status == "stub" and calls[0][0] == a and calls[0][1] is kf
    st = be.stats()
    assert st["keyframes_calls"] == 1 and st["path_calls"] == 1


def test_level1_cache_is_bounded():
    task, scene = _tower("tower-6-s0")
    be = DefaultBackend(task, scene, get_objective("tower"), cache_size=2)
    rng = np.random.default_rng(1)
    keys = set()
    for _ in range(8):
        ro = task.rollout(rng, 12)
        be.end_state(ro.actions)
        keys.add(be.structure(ro.actions).key())
    assert len(keys) > 2 and be.stats()["cache_size"] <= 2


def test_shape_key_equal_for_exchanged_identical_posts_and_one_candidate_per_geometry():
    """tower-3's two posts are identical: the board on c1 or on c2 is one geometry, so
    search keeps one candidate for both (levels 2/3 then fall back on other geometries)."""
    from hybrid.search.core import Candidate, _TopK

    task, scene = _tower("tower-3")
    be = DefaultBackend(task, scene, get_objective("tower"))
    g = be.geometry
    assert (g["c1"].shape, g["c1"].hx, g["c1"].height) == (g["c2"].shape, g["c2"].hx, g["c2"].height)
    on1 = _act(task, "(pick c1 side)", "(place-post-on-table c1 target)",
               "(pick b1 side)", "(place-board-on-post b1 c1)")
    on2 = _act(task, "(pick c2 side)", "(place-post-on-table c2 target)",
               "(pick b1 side)", "(place-board-on-post b1 c2)")
    only_post = on1[:2]
    r1, r2, r3 = be.end_state(on1), be.end_state(on2), be.end_state(only_post)
    assert not r2.cached  # another structure for level 1...
    assert r1.shape_key == r2.shape_key != r3.shape_key  # ...but one geometry
    assert r1.score == pytest.approx(r2.score, abs=1e-6)
    top = _TopK(3)
    for i, (sk, r) in enumerate(((on1, r1), (on2, r2), (only_post, r3))):
        top.offer(Candidate(tuple(sk), r, ("state", i), i), i)
    ranked = top.ranked()
    assert len(ranked) == 2
    assert {c.end.shape_key for c in ranked} == {r1.shape_key, r3.shape_key}
