"""The ``fast-downward`` strategy plugin: plain PDDL handed to Fast Downward (through
unified-planning, or its driver for derived predicates); skipped without it."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("up_fast_downward")

from hybrid.errors import InputError
from hybrid.search import Limits, SearchProblem, get_strategy, make_strategy
from hybrid.search.pddl import validate_plan
from hybrid.symbolic import load_task

REPO = Path(__file__).resolve().parents[2]
BLOCKS = REPO / "pddl" / "blocksworld"


def test_registered_by_entry_point():
    assert get_strategy("fast-downward").name == "fast-downward"


def test_plans_plain_pddl_through_unified_planning():
    task = load_task(BLOCKS / "domain.pddl", BLOCKS / "blocks-3.pddl")
    res = make_strategy("fast-downward").search(SearchProblem(task, None, Limits(time_limit=60)))
    assert res.found and res.stop_reason == "goal-found" and res.options["via"] == "up"
    assert validate_plan(task, res.best_skeleton).valid
    assert len(res.best_skeleton) >= 6  # the Sussman anomaly


def test_derived_predicates_go_to_the_driver(tmp_path):
    import sys

    sys.path.insert(0, str(REPO / "tests" / "symbolic"))
    from test_pddl_features import DERIVED_DOMAIN, DERIVED_PROBLEM

    d, p = tmp_path / "d.pddl", tmp_path / "p.pddl"
    d.write_text(DERIVED_DOMAIN)
    p.write_text(DERIVED_PROBLEM)
    task = load_task(d, p)
    res = make_strategy("fast-downward").search(SearchProblem(task, None, Limits(time_limit=60)))
    assert res.found and res.options["via"] == "driver"
    s = task.init
    for a in res.best_skeleton:
        assert task.is_applicable(s, a)
        s = task.successor(s, a)
    assert task.is_goal(s)


def test_refuses_geometry():
    task = load_task(BLOCKS / "domain.pddl", BLOCKS / "blocks-3.pddl")
    with pytest.raises(InputError, match="plain PDDL"):
        make_strategy("fast-downward").search(SearchProblem(task, None, stop_at_goal=False))


def test_a_timed_out_driver_leaves_no_process(tmp_path, monkeypatch):
    """The driver runs the translator and the search as children; killing the driver
    alone left them running, unlimited, and the caller waiting on their pipes."""
    import os
    import subprocess
    import time

    from hybrid.search import fast_downward as fd

    n = 400  # gripper with 400 balls: the translator alone takes seconds
    balls = " ".join(f"b{i}" for i in range(n))
    (tmp_path / "d.pddl").write_text(GRIPPER)
    (tmp_path / "p.pddl").write_text(
        f"(define (problem g) (:domain gripper-strips) (:objects rooma roomb left right {balls})"
        " (:init (room rooma) (room roomb) (gripper left) (gripper right) (at-robby rooma)"
        " (free left) (free right) " + " ".join(f"(ball b{i}) (at b{i} rooma)" for i in range(n))
        + ") (:goal (and " + " ".join(f"(at b{i} roomb)" for i in range(n)) + ")))")
    groups: list[int] = []
    real = subprocess.Popen

    def spy(*a, **k):
        p = real(*a, **k)
        groups.append(p.pid)
        return p

    monkeypatch.setattr(fd.subprocess, "Popen", spy)
    t0 = time.perf_counter()
    plan, _, dt = fd.fast_downward(tmp_path / "d.pddl", tmp_path / "p.pddl", time_limit=0.5)
    assert plan is None and dt is not None and time.perf_counter() - t0 < 15
    assert groups
    with pytest.raises(ProcessLookupError):
        os.killpg(groups[0], 0)  # nothing left in the driver's process group


GRIPPER = """(define (domain gripper-strips)
  (:predicates (room ?r) (ball ?b) (gripper ?g) (at-robby ?r) (at ?b ?r) (free ?g) (carry ?o ?g))
  (:action move :parameters (?from ?to)
    :precondition (and (room ?from) (room ?to) (at-robby ?from))
    :effect (and (at-robby ?to) (not (at-robby ?from))))
  (:action pick :parameters (?obj ?room ?gripper)
    :precondition (and (ball ?obj) (room ?room) (gripper ?gripper) (at ?obj ?room)
                       (at-robby ?room) (free ?gripper))
    :effect (and (carry ?obj ?gripper) (not (at ?obj ?room)) (not (free ?gripper))))
  (:action drop :parameters (?obj ?room ?gripper)
    :precondition (and (ball ?obj) (room ?room) (gripper ?gripper) (carry ?obj ?gripper)
                       (at-robby ?room))
    :effect (and (at ?obj ?room) (free ?gripper) (not (carry ?obj ?gripper)))))"""
