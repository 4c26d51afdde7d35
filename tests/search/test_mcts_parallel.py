"""mcts-parallel: root-parallel trees with a shared level-1 cache, deterministic per seed."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

import hybrid
from hybrid.errors import InputError
from hybrid.lgp.backend import BackendBase, EndStateResult
from hybrid.search.core import Candidate
from hybrid.search.mcts_parallel import (
    CacheView,
    ParallelMCTS,
    merge_candidates,
    split_budget,
    tree_seeds,
)

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tower6():
    return hybrid.load(REPO / "pddl/tower/domain.pddl", REPO / "pddl/tower/tower-6-s0.pddl",
                       scene=REPO / "geometry/tower-6-s0.yaml")


def _plan(problem, search, *opts, seed=0):
    sol = hybrid.plan(problem, search=search, search_options=list(opts), seed=seed, levels="end")
    return sol.plan, sol.objective, sol.search["evaluated"], sol.search["cache_hits"]


def test_one_tree_one_round_is_plain_mcts(tower6):
    assert _plan(tower6, "mcts", "rollouts=12") == _plan(
        tower6, "mcts-parallel", "rollouts=12", "workers=1", "rounds=1")


def test_same_seed_same_result_and_processes_match_in_process(tower6):
    inline = _plan(tower6, "mcts-parallel", "rollouts=12", "workers=2", "processes=false")
    assert inline == _plan(tower6, "mcts-parallel", "rollouts=12", "workers=2", "processes=false")
    assert inline[0] and inline[1] is not None
    assert inline == _plan(tower6, "mcts-parallel", "rollouts=12", "workers=2")  # 2 processes


def test_trees_get_distinct_derived_seeds_and_split_budget():
    s = tree_seeds(7, 3)
    assert len(set(s)) == 3 and s == tree_seeds(7, 3) and tree_seeds(7, 1) == [7]
    assert split_budget(10, 3) == [4, 3, 3] and sum(split_budget(101, 4)) == 101
    with pytest.raises(InputError):
        ParallelMCTS(["workers=0"])


@dataclass
class _KS:
    k: tuple

    def key(self):
        return self.k


class _FakeBackend(BackendBase):
    name = "fake"

    def __init__(self):
        self.solves = 0

    def cache_key(self, skeleton):
        return _KS(tuple(sorted(skeleton))).key()  # order does not matter, like posts

    def end_state(self, skeleton):
        self.solves += 1
        return EndStateResult(feasible=True, cost=1.0, score=float(sum(skeleton)))


def test_cache_view_shares_results_across_trees():
    inner = _FakeBackend()
    a, b = CacheView(inner), CacheView(inner)
    r = a.end_state((1, 2))
    assert not r.cached and inner.solves == 1
    assert a.end_state((2, 1)).cached and inner.solves == 1  # same structure
    b.absorb(a.take_new())
    hit = b.end_state((2, 1))
    assert hit.cached and hit.score == 3.0 and inner.solves == 1
    assert not b.end_state((3,)).cached and inner.solves == 2
    assert list(b.take_new()) == [(3,)]


def test_a_shared_hit_carries_the_asking_skeletons_action_cost():
    """Two skeletons of different lengths reach one end structure (b2 put back on the
    table, then stacked): the shared cache must not hand the longer one the shorter
    one's action cost (it did: the view stored results with their cost included)."""
    p = hybrid.load(REPO / "pddl/blocksworld/domain.pddl", REPO / "pddl/blocksworld/blocks-3.pddl",
                    scene=REPO / "geometry/blocks-3.yaml")
    t = p.task

    def acts(*names):
        return [t.action_index(n) for n in names]

    short = acts("(pick b2 table)", "(stack b2 b3)")
    padded = acts("(pick b2 table)", "(place b2 table)", "(pick b2 table)", "(stack b2 b3)")
    view = CacheView(p.backend())
    first = view.end_state(short)
    hit = view.end_state(padded)
    alone = p.backend().end_state(padded)
    assert hit.cached and not alone.cached and first.feasible
    assert hit.score == pytest.approx(alone.score, abs=1e-12)
    assert hit.terms["action_cost"] == pytest.approx(4e-3)
    assert first.score - hit.score == pytest.approx(2e-3)
    other = CacheView(p.backend())  # the same through an exchange between trees
    other.absorb(view.take_new())
    assert other.end_state(padded).score == pytest.approx(alone.score, abs=1e-12)


def test_merge_keeps_best_per_state_in_a_fixed_order():
    def c(skel, score, state, found):
        return Candidate(skel, EndStateResult(feasible=True, cost=0.0, score=score), state, found)

    t0 = [c((1,), 5.0, "s1", 3), c((1, 2), 4.0, "s2", 1)]
    t1 = [c((3,), 5.0, "s1", 1), c((4, 5, 6), 9.0, "s3", 2), c((7,), 4.0, "s4", 9)]
    m = merge_candidates([t0, t1], 3)
    # s1: tree 0 wins the tie; at score 4 the shorter skeleton (s4) beats s2
    assert [x.skeleton for x in m] == [(4, 5, 6), (1,), (7,)]


def test_rollouts_none_runs_to_the_evaluation_budget_in_rounds(tower6):
    from hybrid.search import Limits, SearchProblem

    def run():
        sp = SearchProblem(tower6.task, tower6.backend(), Limits(seed=3, max_evaluations=10))
        return ParallelMCTS(["rollouts=none", "workers=2", "rounds=3", "processes=false"]).search(sp)

    a, b = run(), run()
    assert 10 <= a.evaluated <= 10 + 2 * 2  # each tree: 5, a rollout may score two stops
    assert (a.best_skeleton, a.best_score, a.evaluated) == (b.best_skeleton, b.best_score, b.evaluated)
    sp = SearchProblem(tower6.task, tower6.backend(), Limits(seed=0))
    with pytest.raises(InputError, match="rollouts=none"):
        ParallelMCTS(["rollouts=none"]).search(sp)
