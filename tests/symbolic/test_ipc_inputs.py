"""IPC inputs the classical benchmark set met: a cost fluent undefined for some
arguments (IPC-2008 elevators) and ``(either ...)`` argument types (IPC-2002
zenotravel)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hybrid.errors import PDDLError
from hybrid.search import Limits, SearchProblem, make_strategy
from hybrid.search.pddl import validate_plan
from hybrid.symbolic import load_task

LIFT = """(define (domain lift)
  (:requirements :typing :action-costs)
  (:types floor)
  (:predicates (at ?f - floor) (served ?f - floor))
  (:functions (total-cost) - number (travel ?a ?b - floor) - number)
  (:action move :parameters (?a ?b - floor)
    :precondition (at ?a)
    :effect (and (at ?b) (not (at ?a)) (increase (total-cost) (travel ?a ?b))))
  (:action serve :parameters (?f - floor) :precondition (at ?f) :effect (served ?f)))"""
# travel is given between neighbours only: moving f0 -> f2 directly is undefined
LIFT_PROBLEM = """(define (problem l3) (:domain lift) (:objects f0 f1 f2 - floor)
  (:init (at f0) (= (total-cost) 0) (= (travel f0 f1) 1) (= (travel f1 f0) 1)
         (= (travel f1 f2) 1) (= (travel f2 f1) 1))
  (:goal (served f2)) (:metric minimize (total-cost)))"""


def _write(tmp_path: Path, domain: str, problem: str) -> tuple[Path, Path]:
    d, p = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    d.write_text(domain)
    p.write_text(problem)
    return d, p


def test_an_undefined_cost_makes_the_action_inapplicable(tmp_path):
    task = load_task(*_write(tmp_path, LIFT, LIFT_PROBLEM))
    jump = task.action_index("(move f0 f2)")
    assert jump not in task.applicable(task.init)
    assert task.action_index("(move f0 f1)") in task.applicable(task.init)
    for h_costs in ("unit", "real"):
        res = make_strategy("best-first", [f"h_costs={h_costs}"]).search(
            SearchProblem(task, None, Limits(time_limit=20)))
        names = [task.action_name(a) for a in res.best_skeleton]
        assert names == ["(move f0 f1)", "(move f1 f2)", "(serve f2)"]
        assert validate_plan(task, res.best_skeleton).valid


def test_either_in_predicate_declarations(tmp_path):
    dom = """(define (domain zeno) (:requirements :typing)
      (:types aircraft person city - object)
      (:predicates (at ?x - (either person aircraft) ?c - city) (in ?p - person ?a - aircraft))
      (:action board :parameters (?p - person ?a - aircraft ?c - city)
        :precondition (and (at ?p ?c) (at ?a ?c)) :effect (and (in ?p ?a) (not (at ?p ?c))))
      (:action fly :parameters (?a - aircraft ?c ?d - city)
        :precondition (at ?a ?c) :effect (and (at ?a ?d) (not (at ?a ?c))))
      (:action debark :parameters (?p - person ?a - aircraft ?c - city)
        :precondition (and (in ?p ?a) (at ?a ?c)) :effect (and (at ?p ?c) (not (in ?p ?a)))))"""
    prob = """(define (problem z1) (:domain zeno) (:objects plane - aircraft ann - person
      rome paris - city) (:init (at plane rome) (at ann rome)) (:goal (at ann paris)))"""
    task = load_task(*_write(tmp_path, dom, prob))
    res = make_strategy("best-first").search(SearchProblem(task, None, Limits(time_limit=20)))
    assert len(res.best_skeleton) == 3 and validate_plan(task, res.best_skeleton).valid
    # the board action takes a person only: the widened declaration changed no meaning
    with pytest.raises(KeyError):
        task.action_index("(board plane plane rome)")


def test_either_in_action_parameters_is_refused_with_its_place(tmp_path):
    dom = """(define (domain z) (:requirements :typing) (:types a b c - object)
      (:predicates (at ?x - object))
      (:action go :parameters (?x - (either a b))
        :precondition (at ?x) :effect (not (at ?x))))"""
    prob = "(define (problem p) (:domain z) (:objects x - a) (:init (at x)) (:goal (not (at x))))"
    with pytest.raises(PDDLError) as e:
        load_task(*_write(tmp_path, dom, prob))
    assert "either" in str(e.value) and (e.value.line, e.value.column) == (3, 37)
