"""Numerical faults: NaN / Inf in an optimization marks that candidate failed with
a reason, and the search goes on (fault injection through an objective plugin,
tests/reliability/nan_plugin.py, and a tiny NLP for the solver levels 2/3 use)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

import hybrid
from hybrid.lgp.default import DefaultBackend
from hybrid.objectives import default_registry

from .nan_plugin import NaNObjective

POISON = "b4"
FAULT_MODES = ["phi0", "later", "jac", "inf"]


def _skeleton(task, want: list[str]) -> list[int]:
    """The action indices of the named ground actions, applied in order."""
    s, sk = task.init, []
    for name in want:
        a = next(a for a in task.applicable(s) if task.action_name(a) == name)
        sk.append(a)
        s = task.successor(s, a)
    return sk


@pytest.fixture(scope="module")
def skeleton(tower6_problem):
    """pick c1, put it on the table, pick b4, put it on c1 (places the poisoned piece)."""
    return _skeleton(tower6_problem.task, [
        "(pick c1 side)", "(place-post-on-table c1 target)", f"(pick {POISON} side)",
        f"(place-board-on-post {POISON} c1)"])


@pytest.fixture(scope="module")
def skeleton_two_posts(tower6_problem):
    """b4 on two posts: its spread term needs several solver steps, so a fault from the
    second evaluation on ('later') is met mid-solve (b4 on one post is solved at the start)."""
    return _skeleton(tower6_problem.task, [
        "(pick c1 side)", "(place-post-on-table c1 target)", "(pick c2 side)",
        "(place-post-on-table c2 target)", f"(pick {POISON} side)",
        f"(place-board-on-two-posts {POISON} c1 c2)"])


@pytest.mark.parametrize("mode", FAULT_MODES)
def test_poisoned_end_state_is_failed_with_reason(mode, tower6_problem, skeleton, skeleton_two_posts):
    if mode == "later":
        skeleton = skeleton_two_posts
    obj = NaNObjective(poison=POISON, mode=mode)
    be = DefaultBackend(tower6_problem.task, tower6_problem.scene, obj)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = be.end_state(skeleton)
    assert obj.poisoned_builds == 1
    assert res.feasible is False
    assert "numerical-fault" in res.status and "NaN/Inf" in res.status
    assert res.score == -math.inf
    # the same structure without the fault is fine: the failure is the fault's
    clean = DefaultBackend(tower6_problem.task, tower6_problem.scene, NaNObjective(poison="none"))
    assert clean.end_state(skeleton).feasible


@pytest.mark.parametrize("mode", [*FAULT_MODES, "reward"])
@pytest.mark.parametrize("search", ["mcts", "best-first"])
def test_search_continues_past_faults(mode, search, tower6_problem):
    default_registry().register("nan-tower", NaNObjective)
    problem = hybrid.load(tower6_problem.domain, tower6_problem.problem,
                          scene=tower6_problem.scene_path, objective="nan-tower",
                          objective_options={"poison": POISON, "mode": mode})
    opts = ["rollouts=40"] if search == "mcts" else ["max_expansions=40"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sol = hybrid.plan(problem, search=search, search_options=opts, seed=0, levels="end")
    if mode != "reward":
        assert problem.objective.poisoned_builds >= 1, "the fault was hit"
    assert sol.search["evaluated"] > problem.objective.poisoned_builds + 1  # it went on
    assert sol.feasible and sol.plan
    if mode == "later":
        # a structure whose start is already optimal is solved with one evaluation and
        # never meets a fault from the second on; the others must have been failed
        assert problem.objective.faults >= 1
    else:
        assert all(POISON not in a.split() for a in sol.plan)  # never the faulty candidate
    assert math.isfinite(sol.objective) and sol.objective > 20  # a real tower instead


def test_nan_reward_is_marked_failed(tower6_problem, skeleton):
    be = DefaultBackend(tower6_problem.task, tower6_problem.scene,
                        NaNObjective(poison=POISON, mode="reward"))
    res = be.end_state(skeleton)
    assert res.feasible is False and "numerical" in res.status


class _Quadratic:
    """min |x - 1|^2 s.t. x0 + x1 = 1 (EQ), NaN once x0 > ``edge`` (or from the start)."""

    def __init__(self, edge: float, where: str = "phi") -> None:
        self.edge, self.where = edge, where
        self.types = np.array([0, 0, 1], np.int8)
        self.dim = 2

    def initial(self):
        return np.zeros(2)

    def evaluate(self, x):
        phi = np.array([x[0] - 1.0, x[1] - 1.0, x[0] + x[1] - 1.0])
        J = sp.csr_matrix(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
        if x[0] > self.edge:
            if self.where == "phi":
                phi[1] = np.nan
            else:
                J.data[0] = np.inf
        return phi, J


@pytest.mark.parametrize("edge", [-1.0, 0.2])
@pytest.mark.parametrize("where", ["phi", "jac"])
def test_solver_reports_nan_as_failure(edge, where):
    """The KOMO solver (levels 1-3) returns a failed result with a reason, never a
    NaN 'solution' and never an exception."""
    from hybrid.komo.solver import solve

    res = solve(_Quadratic(edge, where))
    assert np.all(np.isfinite(res.x))
    if edge < 0 or where == "phi":  # the NaN region is reached (the optimum x0 = 0.5 > 0.2)
        assert res.feasible is False
        assert "numerical-fault" in res.status
    clean = solve(_Quadratic(10.0))
    assert clean.feasible and np.allclose(clean.x, [0.5, 0.5], atol=1e-4)
