"""The Task API others code against: names, atoms, rollouts, the check command, the benchmark."""

from __future__ import annotations

import json

import numpy as np
import pytest
from symbolic_corpus import PDDL

from hybrid.cli import main
from hybrid.symbolic import load_task

TOWER = (PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl")


def test_names_atoms_and_holds():
    task = load_task(*TOWER)
    assert task.objects == {"side": "table", "target": "table", "c1": "cylinder",
                            "c2": "cylinder", "b1": "board"}
    assert task.types["cylinder"] == "post" and task.types["post"] == "piece"
    assert task.atoms(task.init) == {"(handempty)", "(on c1 side)", "(on c2 side)",
                                     "(on b1 side)"}
    assert task.holds(task.init, "(lt c1 c2)") and not task.holds(task.init, "(lt c2 c1)")
    assert task.holds(task.init, "(build-on target)")  # static: not in the state, still known
    assert task.holds(task.init, "(ON C1 SIDE)")
    with pytest.raises(KeyError):
        task.holds(task.init, "(on c1)")
    with pytest.raises(KeyError):
        task.action_index("(pick c9 side)")
    app = task.applicable(task.init)
    assert app == sorted(app)
    assert [task.action_name(a) for a in app] == ["(pick c1 side)", "(pick c2 side)",
                                                  "(pick b1 side)"]
    assert all(task.is_applicable(task.init, a) for a in app)
    assert task.has_goal and task.is_goal(task.init)
    s = task.successor(task.init, app[0])
    assert hash(s) == hash(task.successor(task.init, app[0])) and s != task.init
    assert not task.is_goal(s) and task.holds(s, "(holding c1)")


def test_rollout_is_seeded_and_replays():
    task = load_task(PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl")
    r1 = task.rollout(np.random.default_rng(3), 12)
    r2 = task.rollout(np.random.default_rng(3), 12)
    assert r1.actions == r2.actions and r1.state == r2.state
    s = task.init
    for a in r1.actions:
        assert a in task.applicable(s)
        s = task.successor(s, a)
    assert s == r1.state
    assert r1.dead_end == (len(r1.actions) < 12)
    if r1.dead_end:
        assert task.applicable(s) == []


def test_goal_free_problem(tmp_path):
    d, p = tmp_path / "d.pddl", tmp_path / "p.pddl"
    d.write_text("(define (domain x) (:requirements :strips) (:predicates (a) (b))"
                 " (:action go :parameters () :precondition (a) :effect (and (b) (not (a)))))")
    p.write_text("(define (problem y) (:domain x) (:init (a)) (:goal (and)))")
    task = load_task(d, p)
    assert not task.has_goal and task.is_goal(task.init)
    assert task.action_name(0) == "(go)" and task.action_index("(go)") == 0
    assert task.atoms(task.successor(task.init, 0)) == {"(b)"}


def test_check_prints_summary(capsys):
    assert main(["check", str(PDDL / "tower" / "domain.pddl"), str(PDDL / "tower" / "tower-3.pddl")]) == 0
    out = capsys.readouterr().out
    assert "ground actions: 10" in out
    assert "place-board-on-two-posts  1" in out
    assert "cylinder (2): c1 c2" in out
    assert "side (fixed)" in out and "- c1" in out
    assert "ground time:" in out


def test_bench_symbolic_json(tmp_path, capsys):
    out = tmp_path / "sym.json"
    assert main(["bench", "symbolic", "--objects", "5", "10", "--rollouts", "3",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [r["objects"] for r in rows] == [5, 10]
    for r in rows:
        assert r["ground_actions"] > 0 and r["ground_time_s"] >= 0 and r["rollout_time_s"] > 0
        assert 0 < r["rollout_steps"] <= 2 * r["objects"]
    assert "steps_per_s" in capsys.readouterr().out
