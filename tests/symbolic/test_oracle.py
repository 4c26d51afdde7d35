"""Our grounded task agrees step by step with unified-planning's SequentialSimulator.

Random walks of 200 steps on every corpus problem (plus our own domains): at
each step the applicable action names and, after the chosen action, the truth
of every fluent atom must match the oracle. The oracle costs ~7 ms per
applicable-actions call on 10 blocks, so on problems with many ground actions
the applicable *set* is compared every few steps (the successor every step).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PDDL, corpus_pairs, needs_corpus

from hybrid.symbolic import load_task

OWN = [
    (PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl"),
    (PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-4.pddl"),
    (PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl"),
]


def _oracle_walk(domain, problem, steps=200, seed=0):
    from unified_planning.shortcuts import SequentialSimulator
    from unified_planning.shortcuts import FluentExp

    task = load_task(domain, problem)
    pr = task.up_problem
    objects = {o.name: o for o in pr.all_objects}
    fluents = {f.name: f for f in pr.fluents}
    # every fluent atom of our state, as a unified-planning expression
    exprs = []
    for i in range(task.num_atoms):
        name, *args = task.atom_name(i).strip("()").split()
        exprs.append(FluentExp(fluents[name], [objects[a] for a in args]))
    every = 1 if task.num_actions <= 150 else 10
    rng = np.random.default_rng(seed)
    checked = 0
    with SequentialSimulator(problem=pr) as sim:
        us = sim.get_initial_state()
        s = task.init
        for step in range(steps):
            for i, e in enumerate(exprs):
                assert us.get_value(e).bool_constant_value() == bool((s >> i) & 1), (
                    f"{problem.name} step {step}: atom {task.atom_name(i)} differs")
            ours = task.applicable(s)
            if step % every == 0 or not ours:
                theirs = {f"({a.name}" + "".join(f" {p}" for p in params) + ")"
                          for a, params in sim.get_applicable_actions(us)}
                assert {task.action_name(a) for a in ours} == theirs, f"{problem.name} step {step}"
                checked += 1
            assert task.is_goal(s) == sim.is_goal(us)
            if not ours:
                break
            a = ours[rng.integers(len(ours))]
            name, *args = task.action_name(a).strip("()").split()
            us = sim.apply(us, pr.action(name), [objects[x] for x in args])
            s = task.successor(s, a)
    assert checked > 0


@needs_corpus
@pytest.mark.parametrize("domain,problem", corpus_pairs(),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_corpus_walk_matches_simulator(domain, problem):
    _oracle_walk(domain, problem)


@pytest.mark.parametrize("domain,problem", OWN, ids=lambda p: p.name)
def test_own_domains_walk_matches_simulator(domain, problem):
    _oracle_walk(domain, problem)
