"""Our grounded task agrees step by step with unified-planning's SequentialSimulator.

Random walks of 200 steps on every corpus problem (plus our own domains): after
every step the truth of every fluent atom must match the oracle's successor,
and the applicable action names must match its applicable set. That oracle
call costs ~7 ms on 10 blocks and ~1 s on 20 (it grounds lazily), so the full
set is compared every step up to 60 ground actions, every 5th step up to 300,
every 20th up to 1000, and never above (20-block blocks-3op has 8800); every
5th step in between, our applicable actions and a random sample of the others
are checked one by one with the simulator's ``is_applicable``.
"""

from __future__ import annotations

import numpy as np
import pytest
from symbolic_corpus import PDDL, corpus_pairs, needs_corpus

from hybrid.symbolic import load_task

OWN = [
    (PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl"),
    (PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-4.pddl"),
    (PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl"),
]


def _oracle_walk(domain, problem, steps=200, seed=0):
    from unified_planning.shortcuts import FluentExp, SequentialSimulator

    task = load_task(domain, problem)
    pr = task.up_problem
    objects = {o.name: o for o in pr.all_objects}
    fluents = {f.name: f for f in pr.fluents}
    # every fluent atom of our state, as a unified-planning expression
    exprs = []
    for i in range(task.num_atoms):
        name, *args = task.atom_name(i).strip("()").split()
        exprs.append(FluentExp(fluents[name], [objects[a] for a in args]))
    A = task.num_actions
    # the oracle's applicable-set call grounds every action (~1 ms each, the first time)
    full_every = 1 if A <= 60 else 5 if A <= 300 else 20 if A <= 1000 else 0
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
            if (full_every and step % full_every == 0) or (not ours and A <= 2000):
                theirs = {f"({a.name}" + "".join(f" {p}" for p in params) + ")"
                          for a, params in sim.get_applicable_actions(us)}
                assert {task.action_name(a) for a in ours} == theirs, f"{problem.name} step {step}"
                checked += 1
            elif step % 5 == 0 or not ours:
                # between full comparisons: ours are applicable there, and a random
                # sample of the others is not (each check grounds an action: ~3 ms)
                others = rng.choice(A, size=4, replace=False)
                for a in [*ours, *(int(x) for x in others if int(x) not in ours)]:
                    name, *args = task.action_name(a).strip("()").split()
                    assert sim.is_applicable(us, pr.action(name), [objects[x] for x in args]) \
                        == (a in ours), f"{problem.name} step {step}: {task.action_name(a)}"
            assert task.is_goal(s) == sim.is_goal(us)
            if not ours:
                break
            a = ours[rng.integers(len(ours))]
            name, *args = task.action_name(a).strip("()").split()
            us = sim.apply(us, pr.action(name), [objects[x] for x in args])
            s = task.successor(s, a)
    assert checked > 0 or A > 1000


@needs_corpus
@pytest.mark.parametrize("domain,problem", corpus_pairs(),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_corpus_walk_matches_simulator(domain, problem):
    _oracle_walk(domain, problem)


@pytest.mark.parametrize("domain,problem", OWN, ids=lambda p: p.name)
def test_own_domains_walk_matches_simulator(domain, problem):
    _oracle_walk(domain, problem)
