"""Delete-relaxation heuristics against exact optima from breadth-first search.

The full reachable state space of small blocksworld problems is enumerated with
our own successor function (itself checked against unified-planning in
test_oracle), and a backward BFS gives the optimal plan length h* of every
state. Then: h_max <= h* (admissible), h_max <= h_ff <= h_add, all are 0 exactly
at goal states (positive goals, unit costs) and inf exactly where the goal is
unreachable even ignoring deletes; the relaxed plan behind h_ff is a valid
relaxed plan.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest
from symbolic_corpus import PDDL

from hybrid.symbolic import load_task
from hybrid.symbolic.heuristics import h_add, h_ff, h_max, relaxed_plan


def state_space(task):
    """All reachable states and the optimal goal distance of each (inf if none)."""
    succ, order = {}, [task.init]
    seen = {task.init}
    q = deque([task.init])
    while q:
        s = q.popleft()
        nxt = [task.successor(s, a) for a in task.applicable(s)]
        succ[s] = nxt
        for t in nxt:
            if t not in seen:
                seen.add(t)
                order.append(t)
                q.append(t)
    pred = {s: [] for s in seen}
    for s, ts in succ.items():
        for t in ts:
            pred[t].append(s)
    dist = {s: math.inf for s in seen}
    q = deque()
    for s in seen:
        if task.is_goal(s):
            dist[s] = 0
            q.append(s)
    while q:
        t = q.popleft()
        for s in pred[t]:
            if dist[s] == math.inf:
                dist[s] = dist[t] + 1
                q.append(s)
    return order, dist


def relaxed_valid(task, state, plan) -> bool:
    g = task.grounding
    F = task.num_atoms
    reached = task.bits(state)[:F].copy()
    for a in plan:
        pre = [i for i in g.pre_pos[a] if i < F]
        if not reached[pre].all():
            return False
        reached[g.add_idx[g.add_ptr[a]:g.add_ptr[a + 1]]] = True
    return bool(reached[g.goal_pos].all())


@pytest.mark.parametrize("problem", ["blocks-3.pddl", "blocks-4.pddl"])
def test_heuristics_against_bfs_optimum(problem):
    task = load_task(PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / problem)
    states, dist = state_space(task)
    assert len(states) > 20 and any(d == 0 for d in dist.values())
    rng = np.random.default_rng(0)
    sample = [states[i] for i in rng.choice(len(states), size=min(150, len(states)), replace=False)]
    if task.init not in sample:
        sample.append(task.init)
    for s in sample:
        hm, hf, ha = h_max(task, s), h_ff(task, s), h_add(task, s)
        assert hm <= dist[s]
        assert hm <= hf <= ha
        if task.is_goal(s):
            assert hm == hf == ha == 0
        else:
            assert hm >= 1 and hf >= 1 and ha >= 1
            plan = relaxed_plan(task, s)
            assert plan is not None and relaxed_valid(task, s, plan)
            assert len(plan) == hf  # unit costs
    assert h_ff(task, task.init) >= 1


def test_blocks3_known_values():
    # Sussman anomaly: optimal plan 6 (unstack b3, place b3, pick b2, stack b2 b3,
    # pick b1, stack b1 b2); h_max is the deepest single goal atom: (on b1 b2) needs
    # clear b1 (1), pick b1 (2), stack b1 b2 (3)
    task = load_task(PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-3.pddl")
    _, dist = state_space(task)
    assert dist[task.init] == 6
    assert h_max(task, task.init) == 3


def test_unreachable_goal_is_inf():
    task = load_task(PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl")
    # holding the board before any post is placed: a dead end, even relaxed
    s = task.successor(task.init, task.action_index("(pick b1 side)"))
    assert task.applicable(s) == []
    assert h_add(task, s) == h_ff(task, s) == h_max(task, s) == math.inf
    assert relaxed_plan(task, s) is None
    assert h_add(task, task.init) == 0  # (handempty) holds initially
