"""The goal objective (what an undeclared domain with a scene gets): the PDDL goal,
reached with a standing end state by the cheapest plan, not the tallest structure."""

from __future__ import annotations

from pathlib import Path

import pytest

import hybrid

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT.parent / "shared" / "cases"


def test_blocks_with_a_scene_reach_the_goal_by_the_shortest_plan():
    d, p = ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl"
    scene = ROOT / "geometry/blocks-4.yaml"
    problem = hybrid.load(d, p, scene)
    assert problem.objective_name == "goal"
    sol = hybrid.plan(problem, levels="path", seed=0)
    assert sol.feasible and sol.end is not None and sol.end.reward == 0.0
    # the same length as the symbolic optimum of the plain problem (breadth-first here)
    plain = hybrid.plan(hybrid.load(d, p), search="best-first", search_options=["heuristic=blind"],
                        levels="end")
    assert len(sol.plan) == len(plain.plan)
    check = hybrid.validate(d, p, sol.to_json(), scene)
    assert check.valid, check.reasons


@pytest.mark.skipif(not (CASES / "shelf").is_dir(), reason="shared cases not present")
def test_the_shelf_case_gets_its_six_action_optimum_by_default():
    """The user's case: the default plan used to be 14 actions (a tower reward for a shelf)."""
    problem = hybrid.load(CASES / "shelf/domain.pddl", CASES / "shelf/shelf-3.pddl", CASES / "shelf/shelf-3.yaml")
    sol = hybrid.plan(problem, levels="end", seed=0)
    assert sol.feasible and len(sol.plan) == 6
