"""Landmarks and lmcount against a hand-computed gripper case, and the default
goal search (lazy greedy, h_ff + lmcount, preferred operators) on gripper, whose
optimal plans need both hands: 6 actions per two balls."""

from __future__ import annotations

from pathlib import Path

import pytest

from hybrid.symbolic import load_task

GRIPPER = """(define (domain gripper-strips)
  (:predicates (room ?r) (ball ?b) (gripper ?g) (at-robby ?r) (at ?b ?r) (free ?g) (carry ?o ?g))
  (:action move :parameters (?from ?to)
    :precondition (and (room ?from) (room ?to) (at-robby ?from))
    :effect (and (at-robby ?to) (not (at-robby ?from))))
  (:action pick :parameters (?obj ?room ?gripper)
    :precondition (and (ball ?obj) (room ?room) (gripper ?gripper) (at ?obj ?room)
                       (at-robby ?room) (free ?gripper))
    :effect (and (carry ?obj ?gripper) (not (at ?obj ?room)) (not (free ?gripper))))
  (:action drop :parameters (?obj ?room ?gripper)
    :precondition (and (ball ?obj) (room ?room) (gripper ?gripper) (carry ?obj ?gripper)
                       (at-robby ?room))
    :effect (and (at ?obj ?room) (free ?gripper) (not (carry ?obj ?gripper)))))"""


def gripper_problem(n: int) -> str:
    balls = [f"ball{i}" for i in range(1, n + 1)]
    return (f"(define (problem g{n}) (:domain gripper-strips) (:objects rooma roomb left right "
            f"{' '.join(balls)}) (:init (room rooma) (room roomb) (gripper left) (gripper right) "
            f"(at-robby rooma) (free left) (free right) "
            f"{' '.join(f'(ball {b}) (at {b} rooma)' for b in balls)}) "
            f"(:goal (and {' '.join(f'(at {b} roomb)' for b in balls)})))")


def _task(tmp_path: Path, n: int):
    d, p = tmp_path / "d.pddl", tmp_path / "p.pddl"
    d.write_text(GRIPPER)
    p.write_text(gripper_problem(n))
    return load_task(d, p)


def test_gripper_landmarks_by_hand(tmp_path):
    from hybrid.symbolic.landmarks import find_landmarks

    task = _task(tmp_path, 1)
    lm = find_landmarks(task)
    F = task.num_atoms
    sets = {frozenset(task.atom_name(int(a)) for a in row if a < F) for row in lm.atoms}
    assert sets == {
        frozenset({"(at ball1 roomb)"}), frozenset({"(at-robby roomb)"}),
        frozenset({"(carry ball1 left)", "(carry ball1 right)"}),  # disjunctive
        frozenset({"(at-robby rooma)"}), frozenset({"(at ball1 rooma)"}),
    }


def test_lmcount_along_a_plan(tmp_path):
    from hybrid.symbolic.landmarks import LandmarkCount

    task = _task(tmp_path, 1)
    h = LandmarkCount(task)
    s = task.init
    st = h.progress(None, task.bits(s))
    values = [h.value(st, task.bits(s))]
    for a in ("(pick ball1 rooma left)", "(move rooma roomb)", "(drop ball1 roomb left)"):
        s = task.successor(s, task.action_index(a))
        st = h.progress(st, task.bits(s))
        values.append(h.value(st, task.bits(s)))
    # 3 landmarks to reach; carry, at-robby roomb, the goal reached one by one
    assert values == [3.0, 2.0, 1.0, 0.0] and task.is_goal(s)


def test_lmcount_counts_a_goal_required_again(tmp_path):
    from hybrid.symbolic.landmarks import LandmarkCount

    task = _task(tmp_path, 1)
    h = LandmarkCount(task)
    s = task.init
    st = h.progress(None, task.bits(s))
    for a in ("(pick ball1 rooma left)", "(move rooma roomb)", "(drop ball1 roomb left)",
              "(pick ball1 roomb left)"):
        s = task.successor(s, task.action_index(a))
        st = h.progress(st, task.bits(s))
    assert h.value(st, task.bits(s)) == 1.0  # every landmark reached; the goal is false again


@pytest.mark.parametrize("landmarks,length", [(True, 29), (False, 37)])
def test_default_goal_search_uses_both_hands(tmp_path, landmarks, length):
    from hybrid.search import Limits, SearchProblem, make_strategy
    from hybrid.search.pddl import validate_plan

    task = _task(tmp_path, 10)
    strat = make_strategy("best-first", [f"landmarks={str(landmarks).lower()}"])
    res = strat.search(SearchProblem(task, None, Limits(time_limit=60)))
    assert res.found and validate_plan(task, res.best_skeleton).valid
    # optimal: 5 trips of pick, pick, move, drop, drop, move, less the last move (29);
    # h_ff alone carries one ball on some trips (37, as Fast Downward's lazy_greedy([ff]))
    assert len(res.best_skeleton) == length
    assert res.options["lazy"] is True


BLOCKS = Path(__file__).resolve().parents[2] / "pddl" / "blocksworld"


def _sussman():
    return load_task(BLOCKS / "domain.pddl", BLOCKS / "blocks-3.pddl")


def _name(task, lm, i):
    F = task.num_atoms
    return "|".join(task.atom_name(int(a)) for a in lm.atoms[i] if a < F)


def test_reasonable_orderings_give_the_tower_order():
    """Sussman: stacking b2 on b3 needs b2 held, so (on b1 b2) achieved first would
    be destroyed: (on b2 b3) ->r (on b1 b2), and never the other way."""
    from hybrid.symbolic.landmarks import find_landmarks

    task = _sussman()
    lm = find_landmarks(task)
    r = {(_name(task, lm, a), _name(task, lm, b)) for a, b in lm.reasonable.tolist()}
    assert ("(on b2 b3)", "(on b1 b2)") in r
    assert ("(holding b2)", "(on b1 b2)") in r  # holding b2 is mutex with b1 on it
    assert ("(on b1 b2)", "(on b2 b3)") not in r


def test_lmcount_follows_fast_downwards_status_rules():
    """Hand-computed on Sussman (11 landmarks, 6 true initially). After (unstack b3 b1):
    (clear b1) is reached, but (handempty) and (clear b3) are false while the
    landmarks they are greedy-necessary for, (holding b1) and (on b2 b3), are not
    reached yet: both count again, 6. Along the optimal plan the count ends at 0;
    stacking b1 on b2 first leaves (on b1 b2) future, as (on b2 b3) is not past."""
    from hybrid.symbolic.landmarks import LandmarkCount

    task = _sussman()

    def values(plan):
        h = LandmarkCount(task)
        s = task.init
        st = h.progress(None, task.bits(s))
        out = [h.value(st, task.bits(s))]
        for a in plan:
            s = task.successor(s, task.action_index(a))
            st = h.progress(st, task.bits(s))
            out.append(h.value(st, task.bits(s)))
        return out, s

    good, s = values(["(unstack b3 b1)", "(place b3 table)", "(pick b2 table)",
                      "(stack b2 b3)", "(pick b1 table)", "(stack b1 b2)"])
    assert task.is_goal(s)
    assert good == [5.0, 6.0, 4.0, 5.0, 2.0, 1.0, 0.0]
    bad, _ = values(["(unstack b3 b1)", "(place b3 table)", "(pick b1 table)", "(stack b1 b2)"])
    # future: (on b1 b2) again, (on b2 b3), (holding b2), and (clear b2) for holding b2
    assert bad[-1] == 4.0


def test_landmark_preferred_operators_are_an_option(tmp_path):
    from hybrid.search import Limits, SearchProblem, make_strategy
    from hybrid.search.pddl import validate_plan

    task = _task(tmp_path, 6)
    strat = make_strategy("best-first", ["landmark_preferred=true"])
    res = strat.search(SearchProblem(task, None, Limits(time_limit=60)))
    assert res.found and validate_plan(task, res.best_skeleton).valid
    assert res.options["landmark_preferred"] is True
