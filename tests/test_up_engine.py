"""hybrid as a unified-planning OneshotPlanner: plans validated by UP itself."""

from __future__ import annotations

from pathlib import Path

import pytest
from unified_planning.shortcuts import (BoolType, Fluent, InstantaneousAction, Not, Object,
                                        OneshotPlanner, PlanValidator, Problem, UserType,
                                        get_environment)

import hybrid.up_engine

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus" / "pddl"


@pytest.fixture(scope="module", autouse=True)
def registered():
    get_environment().credits_stream = None
    hybrid.up_engine.register()


def _validate(problem, plan):
    with PlanValidator(name="sequential_plan_validator") as v:
        return v.validate(problem, plan).status.name


def test_programmatic_problem():
    """A problem built with unified-planning's API, never written by a user as PDDL."""
    Loc = UserType("Loc")
    at = Fluent("at", BoolType(), l=Loc)
    conn = Fluent("conn", BoolType(), a=Loc, b=Loc)
    move = InstantaneousAction("move", a=Loc, b=Loc)
    a, b = move.parameters
    move.add_precondition(at(a))
    move.add_precondition(conn(a, b))
    move.add_precondition(Not(at(b)))
    move.add_effect(at(a), False)
    move.add_effect(at(b), True)
    p = Problem("line")
    p.add_fluent(at, default_initial_value=False)
    p.add_fluent(conn, default_initial_value=False)
    p.add_action(move)
    locs = [Object(f"l{i}", Loc) for i in range(5)]
    p.add_objects(locs)
    for i in range(4):
        p.set_initial_value(conn(locs[i], locs[i + 1]), True)
    p.set_initial_value(at(locs[0]), True)
    p.add_goal(at(locs[4]))
    with OneshotPlanner(name="hybrid") as planner:
        res = planner.solve(p)
    assert res.status.name == "SOLVED_SATISFICING"
    assert len(res.plan.actions) == 4
    assert _validate(p, res.plan) == "VALID"


@pytest.mark.skipif(not CORPUS.exists(), reason="shared corpus not present")
def test_corpus_blocks():
    from unified_planning.io import PDDLReader

    d = CORPUS / "classical-domains/blocks"
    p = PDDLReader().parse_problem(str(d / "domain.pddl"), str(d / "probBLOCKS-5-0.pddl"))
    with OneshotPlanner(name="hybrid") as planner:
        res = planner.solve(p)
    assert res.status.name == "SOLVED_SATISFICING"
    assert _validate(p, res.plan) == "VALID"


def test_a_tower_problem_without_its_scene_is_refused_with_a_reason():
    """unified-planning drops the ';; hybrid:' declarations and knows no scene: the
    tower's goal (handempty) holds initially, and the empty plan is no answer."""
    from unified_planning.io import PDDLReader

    p = PDDLReader().parse_problem(str(ROOT / "pddl/tower/domain.pddl"),
                                   str(ROOT / "pddl/tower/tower-6-s0.pddl"))
    with OneshotPlanner(name="hybrid") as planner:
        res = planner.solve(p)
    assert res.status.name == "UNSUPPORTED_PROBLEM" and res.plan is None
    assert any("scene" in m.message for m in res.log_messages)


def test_a_tower_problem_with_its_scene_is_planned_geometrically():
    from unified_planning.io import PDDLReader

    files = {"domain": str(ROOT / "pddl/tower/domain.pddl"),
             "problem": str(ROOT / "pddl/tower/tower-3.pddl"),
             "scene": str(ROOT / "geometry/tower-3.yaml")}
    p = PDDLReader().parse_problem(files["domain"], files["problem"])
    with OneshotPlanner(name="hybrid", params=files) as planner:
        res = planner.solve(p)
    assert res.status.name == "SOLVED_SATISFICING"
    assert len(res.plan.actions) == 6  # the 3-piece tower: post, board, post
    assert float(res.metrics["objective"]) > 20
    assert _validate(p, res.plan) == "VALID"


def test_unknown_or_incomplete_parameters_are_refused():
    from hybrid.errors import InputError

    with pytest.raises(InputError, match="unknown parameter"):
        OneshotPlanner(name="hybrid", params={"seeed": 1})
    with pytest.raises(InputError, match="domain=FILE"):
        OneshotPlanner(name="hybrid", params={"scene": "geometry/tower-3.yaml"})
