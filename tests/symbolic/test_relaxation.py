"""h_add, h_max, h_ff and helpful actions against a plain-Python reference.

The heuristics run on two compiled kernels (hybrid.symbolic.relaxation: a
generalized Dijkstra to the relaxed fixpoint, and the relaxed-plan closure);
both must give exactly what a direct Bellman-Ford over dicts and a depth-first
best-supporter walk give, on STRIPS, action costs (real and unit), and the ADL
corpus's conditional effects and derived rules.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from symbolic_corpus import PDDL, REPO
from test_grounding import COST_DOMAIN, COST_PROBLEM
from test_landmarks import GRIPPER, gripper_problem

from hybrid.symbolic import heuristics as H
from hybrid.symbolic import load_task

ADL_CORPUS = (REPO / ".." / "shared" / "corpus" / "pddl-adl").resolve()
INF = math.inf


def reference(task, state, use_max=False, unit=False):
    """(h, relaxed plan's action set) by the textbook definitions, over dicts."""
    pre, cost, add_ptr, add_idx, owner = task.relaxed_arrays()
    if unit:
        cost = np.where(owner >= 0, 1.0, 0.0)
    F = task.num_atoms
    b = task.bits(state)
    c = {p: 0.0 for p in range(F) if b[p]}
    rows = [[int(x) for x in r if x != F] for r in pre]
    adds = [add_idx[add_ptr[a]:add_ptr[a + 1]].tolist() for a in range(len(rows))]

    def act_cost(a):
        if any(x not in c for x in rows[a]):
            return INF
        v = 0.0
        for x in rows[a]:
            v = max(v, c[x]) if use_max else v + c[x]
        return v + float(cost[a])

    changed = True
    while changed:
        changed = False
        for a in range(len(rows)):
            v = act_cost(a)
            for q in adds[a]:
                if v < c.get(q, INF):
                    c[q] = v
                    changed = True
    goal = [int(g) for g in task.grounding.goal_pos]
    if any(g not in c for g in goal):
        return INF, None
    if use_max:
        return max((c[g] for g in goal), default=0.0), None
    ac = [act_cost(a) for a in range(len(rows))]
    achievers: dict[int, list[int]] = {}
    for a in range(len(rows)):
        for q in adds[a]:
            achievers.setdefault(q, []).append(a)
    plan: set[int] = set()
    seen: set[int] = set()
    stack = [g for g in goal if c[g] > 0]
    while stack:
        q = stack.pop()
        if q in seen:
            continue
        seen.add(q)
        best = min(achievers[q], key=lambda a: ac[a])  # first on ties, as documented
        plan.add(best)
        stack.extend(x for x in rows[best] if c[x] > 0)
    return sum(float(cost[a]) for a in plan), plan


def _states(task, n=40, seed=0):
    rng = np.random.default_rng(seed)
    return [task.init] + [task.rollout(rng, int(rng.integers(1, 25))).state for _ in range(n)]


def _tasks(tmp_path):
    out = [("blocks-4", load_task(PDDL / "blocksworld" / "domain.pddl",
                                  PDDL / "blocksworld" / "blocks-4.pddl"))]
    (tmp_path / "gd.pddl").write_text(GRIPPER)
    (tmp_path / "gp.pddl").write_text(gripper_problem(4))
    out.append(("gripper-4", load_task(tmp_path / "gd.pddl", tmp_path / "gp.pddl")))
    (tmp_path / "cd.pddl").write_text(COST_DOMAIN)
    (tmp_path / "cp.pddl").write_text(COST_PROBLEM.replace("(not (at x))", "(at z)"))
    out.append(("roads", load_task(tmp_path / "cd.pddl", tmp_path / "cp.pddl")))
    for name in ("airport-adl", "psr-middle-derived"):
        d = ADL_CORPUS / name
        if d.is_dir():
            out.append((name, load_task(d / "domain.pddl", d / "instance-1.pddl")))
    return out


def test_heuristics_match_the_reference(tmp_path):
    for name, task in _tasks(tmp_path):
        assert task.grounding.goal_formula is None, name
        for s in _states(task):
            if task.is_goal(s):
                continue
            for unit in (False, True):
                ref, plan = reference(task, s, unit=unit)
                assert H.h_ff(task, s, unit) == pytest.approx(ref), (name, unit)
                if plan is not None:
                    R = H._relaxed(task, unit)
                    c, ac = H._fixpoint(task, s, False, R)
                    assert set(H._chosen(task, R, c, ac).tolist()) == plan, name
            assert H.h_add(task, s) == pytest.approx(_h_add_ref(task, s)), name
            assert H.h_max(task, s) == reference(task, s, use_max=True)[0], name


def _h_add_ref(task, s):
    pre, cost, add_ptr, add_idx, _ = task.relaxed_arrays()
    F = task.num_atoms
    c = {p: 0.0 for p in range(F) if task.bits(s)[p]}
    changed = True
    while changed:
        changed = False
        for a, r in enumerate(pre):
            ps = [int(x) for x in r if x != F]
            if any(x not in c for x in ps):
                continue
            v = sum(c[x] for x in ps) + float(cost[a])
            for q in add_idx[add_ptr[a]:add_ptr[a + 1]].tolist():
                if v < c.get(q, INF):
                    c[q] = v
                    changed = True
    goal = task.grounding.goal_pos.tolist()
    return sum(c.get(g, INF) for g in goal)


def test_dead_ends_are_inf():
    task = load_task(PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl")
    s = task.successor(task.init, task.action_index("(pick b1 side)"))
    assert H.h_ff(task, s) == H.h_add(task, s) == INF
    assert H.h_ff_helpful(task, s) == (INF, frozenset())


def test_helpful_actions_are_applicable_and_lead_downhill(tmp_path):
    """Subset of the applicable actions (STRIPS: a relaxed-applicable action is
    applicable), and enough to descend: enforced hill-climbing over helpful
    actions alone (breadth-first from each state until h_ff drops) solves gripper."""
    (tmp_path / "d.pddl").write_text(GRIPPER)
    (tmp_path / "p.pddl").write_text(gripper_problem(4))
    task = load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")
    for s in _states(task, 60, seed=3):
        h, helpful = H.h_ff_helpful(task, s)
        if task.is_goal(s):
            assert (h, helpful) == (0.0, frozenset())
        else:
            assert helpful and helpful <= set(task.applicable(s))
    s, h, steps = task.init, H.h_ff(task, task.init), 0
    while h > 0:
        frontier, seen, better = [s], {s}, None
        for _ in range(4):  # gripper's plateaus are at most 2 steps wide
            nxt = []
            for t in frontier:
                for a in sorted(H.h_ff_helpful(task, t)[1]):
                    u = task.successor(t, a)
                    if u not in seen:
                        seen.add(u)
                        nxt.append(u)
                        if H.h_ff(task, u) < h:
                            better = better or u
            if better is not None:
                break
            frontier = nxt
        assert better is not None, f"stuck at h={h}"
        s, h, steps = better, H.h_ff(task, better), steps + 1
    assert task.is_goal(s) and steps <= 11


def test_unit_costs_count_actions(tmp_path):
    (tmp_path / "d.pddl").write_text(COST_DOMAIN)
    (tmp_path / "p.pddl").write_text(COST_PROBLEM.replace("(not (at x))", "(at z)"))
    task = load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")
    # to be at z having visited it: drive x z (10) directly, or x y z (3 + 4)
    assert H.h_ff(task, task.init) == 7.0
    assert H.h_ff(task, task.init, unit=True) == 1.0
    h, helpful = H.h_ff_helpful(task, task.init, unit=True)
    assert h == 1.0 and helpful == {task.action_index("(drive x z)")}


def test_bucket_and_heap_kernels_agree(tmp_path):
    """Whole-number costs go to the bucket queue, others to the heap: on
    the same input both give the same atom and action costs, with and without the
    early stop; a value past ``buckets`` makes the bucket kernel decline (the
    caller then grows them or uses the heap)."""
    from hybrid.symbolic import relaxation as K

    for name, task in _tasks(tmp_path):
        for unit in (False, True):
            R = H._relaxed(task, unit)
            assert R.integral
            for s in _states(task, 15):
                for use_max in (False, True):
                    for goals in (R.goals, -1):
                        args = (task.bits(s), R.pre, R.cost, R.unsat, R.use_ptr, R.use_act,
                                R.add_ptr, R.add_idx, use_max, R.goal_mask, goals)
                        c1, a1, _ = K.fixpoint(*args, 0)
                        c2, a2, ok = K.fixpoint(*args, 1 << 20)
                        assert ok and np.array_equal(c1, c2) and np.array_equal(a1, a2), name
                    if np.isfinite(c1).any() and c1[np.isfinite(c1)].max() >= 1:
                        assert not K.fixpoint(*args, 1)[2]


def test_the_early_stop_changes_no_heuristic_value(tmp_path):
    """Stopped once the goals are final, the fixpoint agrees with the whole one on
    every atom and action as cheap as the dearest goal, and h_add, h_max, h_ff,
    the relaxed plan and the helpful actions are the same; it does stop early."""
    stopped = 0
    for name, task in _tasks(tmp_path):
        R = H._relaxed(task, True)
        for s in _states(task, 20, seed=5):
            if task.is_goal(s):
                continue
            for use_max in (False, True):
                ce, ae = H._fixpoint(task, s, use_max, R)
                cf, af = H._fixpoint(task, s, use_max, R, early=False)
                goal = np.asarray(task.grounding.goal_pos)
                G = cf[goal].max() if len(goal) else 0.0
                assert np.array_equal(ce[cf <= G], cf[cf <= G]), name
                assert np.array_equal(ae[af <= G], af[af <= G]), name
                assert (ce >= cf).all()
                stopped += int((ce != cf).any())
            chosen_e = H._chosen(task, R, *H._fixpoint(task, s, False, R))
            chosen_f = H._chosen(task, R, *H._fixpoint(task, s, False, R, early=False))
            assert (chosen_e is None) == (chosen_f is None), name
            if chosen_e is not None:
                assert np.array_equal(chosen_e, chosen_f), name
    assert stopped > 0  # somewhere the stop left atoms unfinished


def test_fractional_costs_take_the_heap(tmp_path):
    (tmp_path / "cd.pddl").write_text(COST_DOMAIN)
    (tmp_path / "cp.pddl").write_text(COST_PROBLEM.replace("(not (at x))", "(at z)"))
    task = load_task(tmp_path / "cd.pddl", tmp_path / "cp.pddl")
    R = H._relaxed(task)
    task.cache["relaxed"] = type(R)(**{**R.__dict__, "cost": R.cost + 0.5, "integral": False})
    # drive x z (10.5) against x y z (3.5 + 4.5)
    assert H.h_ff(task, task.init) == 8.0


def test_actions_without_preconditions_start_the_fixpoint(tmp_path):
    (tmp_path / "d.pddl").write_text("""(define (domain free)
  (:predicates (a) (b) (g))
  (:action start :parameters () :precondition (and) :effect (a))
  (:action mid :parameters () :precondition (a) :effect (b))
  (:action go :parameters () :precondition (and (a) (b)) :effect (g)))""")
    (tmp_path / "p.pddl").write_text("(define (problem p) (:domain free) (:init) (:goal (g)))")
    task = load_task(tmp_path / "d.pddl", tmp_path / "p.pddl")
    # h_add: a 1, b 2, g 1 + 2 + 1 = 4; h_max: g 3; the relaxed plan is all three
    assert H.h_add(task, task.init) == 4.0
    assert H.h_max(task, task.init) == 3.0
    assert H.h_ff(task, task.init) == 3.0
    _, helpful = H.h_ff_helpful(task, task.init)
    assert helpful == {task.action_index("(start)")}


def test_buckets_grow_when_a_state_needs_more(tmp_path):
    (tmp_path / "cd.pddl").write_text(COST_DOMAIN)
    (tmp_path / "cp.pddl").write_text(COST_PROBLEM.replace("(not (at x))", "(at z)"))
    task = load_task(tmp_path / "cd.pddl", tmp_path / "cp.pddl")
    task.cache["buckets"] = 2  # fewer than the values 3, 4, 7, 10 need
    assert H.h_ff(task, task.init) == 7.0
    assert H.h_add(task, task.init) == pytest.approx(_h_add_ref(task, task.init))
    assert task.cache["buckets"] == 16
