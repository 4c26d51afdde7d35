"""The shared regression cases (../shared/cases; skipped where absent) plan and validate."""

from __future__ import annotations

from pathlib import Path

import pytest

import hybrid

CASES = Path(__file__).resolve().parents[3] / "shared" / "cases"
pytestmark = pytest.mark.skipif(not CASES.is_dir(), reason="../shared/cases is not beside the checkout")


def _run(domain, problem, scene, **kw):
    d, p, s = (CASES / x for x in (domain, problem, scene))
    sol = hybrid.plan(hybrid.load(d, p, scene=s), seed=0, **kw)
    check = hybrid.validate(d, p, sol.to_json(), scene=s)
    return sol, check


def test_the_shelf_with_the_default_search_is_the_6_action_optimum_with_a_valid_path():
    sol, check = _run("shelf/domain.pddl", "shelf/shelf-3.pddl", "shelf/shelf-3.yaml")
    assert sol.search["strategy"] == "best-first" and len(sol.plan) == 6
    assert sol.feasible and check.valid, check.reasons


def test_an_interim_place_keeps_clear_of_the_wall():
    """beam's 28-action plan on the walled shelf puts boxes down on the table in
    between; a spot inside the wall made its keyframes infeasible."""
    sol, check = _run("shelf/domain-obst.pddl", "shelf/shelf-3-wall.pddl", "shelf/shelf-3-wall.yaml",
                      search="beam", time_limit=30)
    assert len(sol.plan) > 6  # it does place boxes in between
    assert sol.feasible and check.valid, check.reasons


def test_sort_6_with_cylinders_beside_boxes_plans_and_validates():
    sol, check = _run("sort/domain.pddl", "sort/sort-6.pddl", "sort/sort-6.yaml")
    assert sol.feasible and check.valid, check.reasons
