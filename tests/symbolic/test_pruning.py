"""Relaxed-reachability pruning: actions that no reachable state can apply are left
out of the heuristics' indexes and of the successor generator, and nothing
reachable changes: the applicable actions of every visited state and the
heuristic values are those of the unpruned task."""

from __future__ import annotations

import numpy as np
import pytest
from symbolic_corpus import PDDL, REPO
from test_relaxation import reference

from hybrid.symbolic import heuristics as H
from hybrid.symbolic import load_task

ADL_CORPUS = (REPO / ".." / "shared" / "corpus" / "pddl-adl").resolve()

DOMAIN = """(define (domain locked)
  (:constants vault)
  (:predicates (at ?x) (key) (road ?x ?y))
  (:action go :parameters (?x ?y) :precondition (and (at ?x) (road ?x ?y))
    :effect (and (at ?y) (not (at ?x))))
  (:action unlock :parameters (?x) :precondition (and (at ?x) (key))
    :effect (at vault))
  (:action forge :parameters () :precondition (at vault) :effect (key)))"""
PROBLEM = """(define (problem p) (:domain locked) (:objects a b c)
  (:init (at a) (road a b) (road b c) (road c a)) (:goal (at c)))"""


def test_actions_behind_an_unreachable_precondition_are_pruned(tmp_path):
    (tmp_path / "d.pddl").write_text(DOMAIN)
    (tmp_path / "p.pddl").write_text(PROBLEM)
    task = load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")
    before = [task.applicable(task.init)]
    H.h_ff(task, task.init)  # builds the relaxed arrays, and prunes
    # (key) and (at vault) need each other: (forge) and the four (unlock ?x) are
    # applicable nowhere, though neither atom is static (the grounder keeps them)
    assert task.grounding.num_actions == 8
    assert task.cache["pruned_actions"] == 5
    s, seen = task.init, []
    for a in ("(go a b)", "(go b c)"):
        seen.append(task.applicable(s))
        s = task.successor(s, task.action_index(a))
    assert seen[0] == before[0] and task.is_goal(s)
    assert H.h_ff(task, task.init) == 2.0


def _walk_states(task, n=30, seed=0):
    rng = np.random.default_rng(seed)
    return [task.init] + [task.rollout(rng, int(rng.integers(1, 30))).state for _ in range(n)]


@pytest.mark.parametrize("where", ["blocks", "airport-adl", "freecell", "psr-middle-derived",
                                   "schedule-adl"])
def test_pruning_changes_nothing_reachable(where):
    if where == "blocks":
        d, p = PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-4.pddl"
    else:
        if not (ADL_CORPUS / where).is_dir():
            pytest.skip("../shared/corpus/pddl-adl absent")
        d, p = ADL_CORPUS / where / "domain.pddl", ADL_CORPUS / where / "instance-1.pddl"
    plain = load_task(d, p, warn=False)
    states = _walk_states(plain)
    apps = [plain.applicable(s) for s in states]  # before any heuristic prunes `plain`
    pruned = load_task(d, p, warn=False)
    H.h_ff(pruned, pruned.init)
    assert "pruned_actions" in pruned.cache
    for s, app in zip(states, apps):
        assert pruned.applicable(s) == app
        if pruned.grounding.goal_formula is None and not pruned.is_goal(s):
            assert H.h_ff(pruned, s) == pytest.approx(reference(pruned, s)[0])
