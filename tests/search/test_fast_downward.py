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
    import time

    from hybrid.search import fast_downward as fd

    n = 200  # reverse a tower of 200 blocks: the translator alone takes seconds
    blocks = [f"b{i}" for i in range(n)]
    tower = " ".join(f"(on {b} {a})" for a, b in zip(["table", *blocks], blocks))
    goal = " ".join(f"(on {a} {b})" for a, b in zip(blocks, [*blocks[1:], "table"]))
    (tmp_path / "p.pddl").write_text(
        f"(define (problem rev) (:domain blocksworld) (:objects table - surface "
        f"{' '.join(blocks)} - block) (:init (handempty) {tower} (clear {blocks[-1]})) "
        f"(:goal (and {goal})))")
    work = tmp_path / "fd-work"  # the driver's working folder, known to the test

    class Folder:
        def __init__(self, **_):
            work.mkdir()

        def __enter__(self):
            return str(work)

        def __exit__(self, *exc):
            return False

    monkeypatch.setattr(fd.tempfile, "TemporaryDirectory", Folder)
    t0 = time.perf_counter()
    plan, _, dt = fd.fast_downward(BLOCKS / "domain.pddl", tmp_path / "p.pddl", time_limit=0.5)
    assert plan is None and dt is not None and time.perf_counter() - t0 < 15
    time.sleep(0.5)
    left = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and os.readlink(proc / "cwd").startswith(str(work)):
                left.append(proc.name)
        except OSError:
            continue
    assert not left  # neither the translator nor the search outlives the call

