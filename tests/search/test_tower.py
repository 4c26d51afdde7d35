"""The strategies on a real tower instance with the KOMO level-1 backend.

Reference: best-first with no budget and no pruning enumerates every reachable
symbolic end state (each scored once); MCTS run to exhaustion and a beam wider
than any layer must reach the same optimum. One backend is shared, so each
distinct end structure is optimized once (its cache is by structure).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hybrid.search import Limits, SearchProblem, make_strategy

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tower6():
    pddl, yaml = ROOT / "pddl/tower/tower-6-s0.pddl", ROOT / "geometry/tower-6-s0.yaml"
    if not pddl.exists() or not yaml.exists():
        pytest.skip("tower-6-s0 instance not in the repository")
    from hybrid.lgp import DefaultBackend
    from hybrid.objectives import get_objective
    from hybrid.symbolic import load_task
    from hybrid.world import load_scene

    task = load_task(ROOT / "pddl/tower/domain.pddl", pddl)
    backend = DefaultBackend(task, load_scene(yaml, task=task), get_objective("tower"))
    return task, backend


def test_every_strategy_reaches_the_enumerated_optimum(tower6):
    task, backend = tower6
    ref = make_strategy("best-first", ["prune_infeasible=false"]).search(
        SearchProblem(task, backend, Limits(top_k=3)))
    assert ref.stop_reason == "exhausted" and ref.found
    # a stopping point is a state with the hand empty: never scored while holding
    assert all(task.is_goal(_end(task, c.skeleton)) for c in ref.candidates)
    for name, opts in [("mcts", ["rollouts=100000"]), ("beam", ["width=100000"])]:
        res = make_strategy(name, opts).search(SearchProblem(task, backend, Limits(seed=0)))
        assert res.stop_reason == "exhausted", (name, res.summary())
        assert res.best_score == pytest.approx(ref.best_score), name
        assert res.best.feasible
    # more than a single stack of posts: the optimum uses boards
    assert any("board" in task.action_name(a) for a in ref.best_skeleton)


def _end(task, skeleton):
    s = task.init
    for a in skeleton:
        s = task.successor(s, a)
    return s
