"""MCTS on goals (issue 16, item 4): rollouts follow h_ff's preferred operators, the
heuristic best-first uses, so a plain-PDDL goal is reached where random rollouts
wander; geometric runs (an objective) keep random rollouts."""

from __future__ import annotations

from pathlib import Path

import pytest

import hybrid
from hybrid.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
DOMAIN, PROBLEM = ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-6.pddl"


def _plan(rollout: str, n: int = 30) -> hybrid.Solution:
    return hybrid.plan(hybrid.load(DOMAIN, PROBLEM), search="mcts", seed=0,
                       search_options=[f"rollout={rollout}", f"rollouts={n}"], levels="end")


def test_helpful_rollouts_reach_the_goal_where_random_ones_do_not():
    random, helpful = _plan("random"), _plan("auto")
    assert not random.plan  # 30 random rollouts of blocks-6 reach no goal
    assert helpful.plan and helpful.search["options"]["rollout"] == "auto"
    check = hybrid.validate(DOMAIN, PROBLEM, helpful.to_json())
    assert check.valid, check.reasons


def test_geometric_runs_keep_random_rollouts():
    from hybrid.search.core import Limits, SearchContext, SearchProblem
    from hybrid.search.mcts import MCTSOptions, MCTSRun

    problem = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-3.pddl",
                          scene=ROOT / "geometry/tower-3.yaml")
    sp = SearchProblem(task=problem.task, backend=problem.backend(), limits=Limits())
    run = MCTSRun(SearchContext(sp, "mcts"), MCTSOptions(rollouts=1))
    assert run._helpful is None
    plain = SearchProblem(task=hybrid.load(DOMAIN, PROBLEM).task, limits=Limits())
    assert MCTSRun(SearchContext(plain, "mcts"), MCTSOptions(rollouts=1))._helpful is not None


def test_bad_share_is_refused():
    with pytest.raises(InputError, match="helpful_share"):
        hybrid.plan(hybrid.load(DOMAIN, PROBLEM), search="mcts", search_options=["helpful_share=2"])
