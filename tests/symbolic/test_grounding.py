"""The grounder against a brute-force enumeration through unified-planning's own API.

For small problems every type-consistent parameter tuple is enumerated with
itertools, filtered by the static preconditions and equalities evaluated by
substituting into unified-planning's expressions; the surviving ground actions
must be exactly ours, with the same preconditions and effects.
"""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from symbolic_corpus import CORPUS, PDDL, needs_corpus

from hybrid.symbolic import load_task

SMALL = [
    (PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl"),
    (PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-3.pddl"),
    (PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl"),
]
SMALL_CORPUS = [
    ("classical-domains/hanoi/domain.pddl", "classical-domains/hanoi/pfile3.pddl"),
    ("classical-domains/blocks-3op/domain.pddl", "classical-domains/blocks-3op/pfile3.pddl"),
    ("tmkit/tm-blocks.pddl", "tmkit/tm-sussman.pddl"),
    ("potassco-ipc2000-blocks-typed/domain.pddl", "potassco-ipc2000-blocks-typed/instance-1.pddl"),
]


def _atom(node) -> str:
    """unified-planning's 'on(b1, b2)' -> '(on b1 b2)'."""
    s = str(node)
    m = re.match(r"^([^\s(]+)(?:\((.*)\))?$", s)
    args = [a.strip() for a in m.group(2).split(",")] if m.group(2) else []
    return "(" + " ".join([m.group(1), *args]) + ")"


def _literals(node, out):
    if node.is_and():
        for a in node.args:
            _literals(a, out)
    else:
        out.append(node)


def brute_force(task):
    """name -> (pos pre, neg pre, add, del) as atom-string sets, fluent atoms only."""
    pr = task.up_problem
    em = pr.environment.expression_manager
    static = {f.name for f in pr.fluents} - {e.fluent.fluent().name for a in pr.actions
                                               for e in a.effects}
    init = {_atom(k) for k, v in pr.explicit_initial_values.items() if v.is_true()}
    out = {}
    for act in pr.actions:
        doms = [list(pr.objects(p.type)) for p in act.parameters]
        for combo in itertools.product(*doms):
            sub = {em.ParameterExp(p): em.ObjectExp(o) for p, o in zip(act.parameters, combo)}
            lits = []
            for pre in act.preconditions:
                _literals(pre.substitute(sub), lits)
            ok, pos, neg = True, set(), set()
            for lit in lits:
                positive = not lit.is_not()
                inner = lit.arg(0) if lit.is_not() else lit
                if inner.is_equals():
                    ok &= (str(inner.arg(0)) == str(inner.arg(1))) == positive
                elif inner.fluent().name in static:
                    ok &= (_atom(inner) in init) == positive
                else:
                    (pos if positive else neg).add(_atom(inner))
            if not ok:
                continue
            add, dele = set(), set()
            for e in act.effects:
                if e.is_increase():
                    continue
                f = _atom(e.fluent.substitute(sub))
                (add if e.value.is_true() else dele).add(f)
            name = "(" + " ".join([act.name, *(o.name for o in combo)]) + ")"
            out[name] = (pos, neg, add, dele)
    return out


def ours(task):
    g = task.grounding
    F = task.num_atoms
    out = {}
    for a in range(task.num_actions):
        pos = {task.atom_name(i) for i in g.pre_pos[a] if i < F}
        neg = {task.atom_name(i) for i in g.pre_neg[a] if i < F}
        add = {task.atom_name(i) for i in g.add_idx[g.add_ptr[a]:g.add_ptr[a + 1]]}
        dele = {task.atom_name(i) for i in g.del_idx[g.del_ptr[a]:g.del_ptr[a + 1]]}
        out[task.action_name(a)] = (pos, neg, add, dele)
    return out


def _check(domain, problem):
    task = load_task(domain, problem)
    want, got = brute_force(task), ours(task)
    assert set(got) == set(want)
    for name in want:
        assert got[name] == want[name], name
    counts = task.schema_counts()
    for act in task.up_problem.actions:
        assert counts[act.name] == sum(1 for n in want if n[1:].split()[0] == act.name)
    for a in range(task.num_actions):
        assert task.action_index(task.action_name(a)) == a


@pytest.mark.parametrize("domain,problem", SMALL, ids=lambda p: p.name)
def test_grounding_matches_brute_force_own(domain, problem):
    _check(domain, problem)


@needs_corpus
@pytest.mark.parametrize("domain,problem", SMALL_CORPUS, ids=lambda p: p.split("/")[-1])
def test_grounding_matches_brute_force_corpus(domain, problem):
    _check(CORPUS / domain, CORPUS / problem)


def test_static_lt_filters_two_post_placements():
    task = load_task(PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl")
    names = {task.action_name(a) for a in range(task.num_actions)}
    assert "(place-board-on-two-posts b1 c1 c2)" in names
    assert "(place-board-on-two-posts b1 c2 c1)" not in names  # (lt c2 c1) is false
    with pytest.raises(KeyError):
        task.action_index("(place-board-on-two-posts b1 c2 c1)")
    assert task.schema_counts()["place-board-on-two-posts"] == 2 * 3  # 2 boards x 3 ordered pairs


COST_DOMAIN = """(define (domain roads)
  (:requirements :strips :typing :action-costs :negative-preconditions :equality)
  (:types place)
  (:predicates (at ?p - place) (road ?a ?b - place) (visited ?p - place))
  (:functions (total-cost) - number (len ?a ?b - place) - number)
  (:action drive :parameters (?a ?b - place)
    :precondition (and (at ?a) (road ?a ?b) (not (= ?a ?b)))
    :effect (and (at ?b) (not (at ?a)) (visited ?b) (increase (total-cost) (len ?a ?b))))
  (:action wait :parameters (?a - place)
    :precondition (at ?a)
    :effect (and (increase (total-cost) 2)))
  (:action look :parameters (?a - place) :precondition (at ?a) :effect (visited ?a)))"""
COST_PROBLEM = """(define (problem r1) (:domain roads) (:objects x y z - place)
  (:init (at x) (road x y) (road y z) (road x z) (= (len x y) 3) (= (len y z) 4) (= (len x z) 10))
  (:goal (and (visited z) (not (at x)))) (:metric minimize (total-cost)))"""


def test_action_costs(tmp_path):
    d, p = tmp_path / "d.pddl", tmp_path / "p.pddl"
    d.write_text(COST_DOMAIN)
    p.write_text(COST_PROBLEM)
    task = load_task(d, p)
    assert task.action_cost(task.action_index("(drive x y)")) == 3.0
    assert task.action_cost(task.action_index("(drive x z)")) == 10.0
    assert task.action_cost(task.action_index("(wait y)")) == 2.0
    assert task.action_cost(task.action_index("(look z)")) == 0.0  # no increase: free
    assert task.schema_counts()["drive"] == 3  # only the static roads
    s = task.successor(task.init, task.action_index("(drive x z)"))
    assert task.is_goal(s) and not task.is_goal(task.init)
    assert task.holds(s, "(road x y)") and not task.holds(s, "(road y x)")


def test_unit_costs_without_metric():
    task = load_task(PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-3.pddl")
    assert np.all(task.grounding.cost == 1.0)


def test_too_many_groundings_is_an_input_error(monkeypatch):
    from hybrid.errors import PDDLError
    from hybrid.symbolic import grounding

    monkeypatch.setattr(grounding, "MAX_JOIN_ROWS", 5)
    with pytest.raises(PDDLError) as ei:
        load_task(PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl")
    assert "candidate groundings" in ei.value.message and ei.value.line is not None
