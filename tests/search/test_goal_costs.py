"""The default goal search on a task with action costs: h_ff counting actions
(``h_costs=unit``, as lama-first) against h_ff over the costs, on a small
elevators-like task (slow lifts serving half the floors each, a fast one every
other floor; costs as IPC-2008 elevators: a stop cost plus the distance)."""

from __future__ import annotations

import random

import pytest

from hybrid.search import Limits, SearchProblem, make_strategy
from hybrid.search.pddl import validate_plan
from hybrid.symbolic import load_task

LIFTS = """(define (domain lifts)
  (:requirements :typing :action-costs)
  (:types lift passenger floor)
  (:predicates (lift-at ?l - lift ?f - floor) (at ?p - passenger ?f - floor)
               (in ?p - passenger ?l - lift) (serves ?l - lift ?f - floor))
  (:functions (total-cost) - number (travel ?l - lift ?a ?b - floor) - number)
  (:action move :parameters (?l - lift ?a ?b - floor)
    :precondition (and (lift-at ?l ?a) (serves ?l ?b))
    :effect (and (lift-at ?l ?b) (not (lift-at ?l ?a)) (increase (total-cost) (travel ?l ?a ?b))))
  (:action board :parameters (?p - passenger ?l - lift ?f - floor)
    :precondition (and (at ?p ?f) (lift-at ?l ?f))
    :effect (and (in ?p ?l) (not (at ?p ?f))))
  (:action leave :parameters (?p - passenger ?l - lift ?f - floor)
    :precondition (and (in ?p ?l) (lift-at ?l ?f))
    :effect (and (at ?p ?f) (not (in ?p ?l)))))"""

def problem(floors: int, people: int, seed: int) -> str:
    """Travel costs 6 + distance on a slow lift, 2 + 3 x distance on the fast one;
    each passenger from one random floor to another."""
    rng = random.Random(seed)
    lifts = {"slow0": range(floors // 2 + 1), "slow1": range(floors // 2, floors),
             "fast": range(0, floors, 2)}
    init = ["(= (total-cost) 0)"]
    for lift, served in lifts.items():
        stop, per = (2, 3) if lift == "fast" else (6, 1)
        init.append(f"(lift-at {lift} f{served[0]})")
        init += [f"(serves {lift} f{f})" for f in served]
        init += [f"(= (travel {lift} f{a} f{b}) {stop + abs(a - b) * per})"
                 for a in served for b in served if a != b]
    goal = []
    for i in range(people):
        a, b = rng.sample(range(floors), 2)
        init.append(f"(at p{i} f{a})")
        goal.append(f"(at p{i} f{b})")
    objects = (" ".join(f"f{i}" for i in range(floors)) + " - floor "
               + " ".join(f"p{i}" for i in range(people)) + " - passenger slow0 slow1 fast - lift")
    return (f"(define (problem e) (:domain lifts) (:objects {objects}) (:init {' '.join(init)}) "
            f"(:goal (and {' '.join(goal)})) (:metric minimize (total-cost)))")


def _task(tmp_path, floors=8, people=4, seed=0):
    (tmp_path / "d.pddl").write_text(LIFTS)
    (tmp_path / "p.pddl").write_text(problem(floors, people, seed))
    return load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")


def _search(task, *opts, budget=None):
    strat = make_strategy("best-first", list(opts) + ([f"max_expansions={budget}"] if budget else []))
    return strat.search(SearchProblem(task, None, Limits(time_limit=60)))


def test_unit_h_solves_within_a_budget_where_cost_h_does_not(tmp_path):
    task = _task(tmp_path)
    unit = _search(task, budget=300)
    assert unit.found and unit.options["h_costs"] == "unit" and unit.expanded < 150
    assert validate_plan(task, unit.best_skeleton).valid
    real = _search(task, "h_costs=real", budget=300)
    assert not real.found and real.stop_reason == "max-expansions"
    real = _search(task, "h_costs=real")  # it gets there with ~800 states
    assert real.found and real.expanded > 500 and validate_plan(task, real.best_skeleton).valid


def test_bad_h_costs_is_an_input_error():
    from hybrid.errors import InputError

    with pytest.raises(InputError, match="h_costs"):
        make_strategy("best-first", ["h_costs=length"])
