"""h^2 mutexes against the enumerated state spaces of small tasks.

Sound: no pair of atoms that holds together in some reachable state is called a
mutex (checked on every reachable state of blocks-4, gripper-3 and a
conditional-effect task). Useful: the blocksworld mutexes that reasonable
orderings rest on are found (a block that is held has nothing on it, a hand
that holds is not empty).
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from symbolic_corpus import PDDL, REPO
from test_landmarks import GRIPPER, gripper_problem

from hybrid.symbolic import load_task
from hybrid.symbolic.mutex import find_mutexes

ADL_CORPUS = (REPO / ".." / "shared" / "corpus" / "pddl-adl").resolve()


def reachable(task, limit=200_000):
    seen = {task.init}
    q = deque([task.init])
    while q:
        s = q.popleft()
        for a in task.applicable(s):
            t = task.successor(s, a)
            if t not in seen:
                seen.add(t)
                q.append(t)
                assert len(seen) < limit
    return seen


def assert_sound(task):
    m = find_mutexes(task)
    assert m is not None
    F = task.num_atoms
    together = np.zeros((F, F), dtype=bool)
    for s in reachable(task):
        b = task.bits(s)[:F]
        together |= np.outer(b, b)
    called = np.array([m.row(p) for p in range(F)])
    assert not (called & together).any()
    assert (called == called.T).all()
    return m, together, called


def test_blocks4_mutexes_are_sound_and_find_the_tower_facts():
    task = load_task(PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-4.pddl")
    m, together, called = assert_sound(task)
    idx = {task.atom_name(i): i for i in range(task.num_atoms)}
    blocks = sorted({n.split()[1].rstrip(")") for n in idx if n.startswith("(holding")})
    x, y = blocks[0], blocks[1]
    assert m.mutex(idx[f"(holding {x})"], idx["(handempty)"])
    assert m.mutex(idx[f"(on {y} {x})"], idx[f"(clear {x})"])
    assert m.mutex(idx[f"(holding {x})"], idx[f"(on {y} {x})"])
    # blocksworld's mutexes are all pairs: h^2 finds every pair never together
    reach = together.diagonal()
    assert (called | together)[np.ix_(reach, reach)].all()


def test_gripper_mutexes_are_sound(tmp_path):
    (tmp_path / "d.pddl").write_text(GRIPPER)
    (tmp_path / "p.pddl").write_text(gripper_problem(3))
    task = load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")
    m, _, _ = assert_sound(task)
    idx = {task.atom_name(i): i for i in range(task.num_atoms)}
    assert m.mutex(idx["(at-robby rooma)"], idx["(at-robby roomb)"])
    assert m.mutex(idx["(carry ball1 left)"], idx["(free left)"])


def test_conditional_effects_are_over_approximated():
    d = ADL_CORPUS / "airport-adl"
    if not d.is_dir():
        pytest.skip("../shared/corpus/pddl-adl absent")
    task = load_task(d / "domain.pddl", d / "instance-1.pddl")
    assert task.grounding.cond_effects
    assert_sound(task)


def test_no_mutexes_for_derived_predicates_or_without_time():
    d = ADL_CORPUS / "psr-middle-derived"
    if d.is_dir():
        task = load_task(d / "domain.pddl", d / "instance-1.pddl")
        assert find_mutexes(task) is None
    task = load_task(PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-4.pddl")
    assert find_mutexes(task, time_budget_s=-1.0) is None  # unfinished: not sound, not given


@pytest.mark.parametrize("name", ["openstacks-adl", "freecell"])
def test_corpus_mutexes_are_sound(name):
    d = ADL_CORPUS / name
    if not d.is_dir():
        pytest.skip("../shared/corpus/pddl-adl absent")
    assert_sound(load_task(d / "domain.pddl", d / "instance-1.pddl"))
