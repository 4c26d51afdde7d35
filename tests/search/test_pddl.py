"""Plain PDDL through the search layer: every blocksworld/hanoi corpus plan validates.

Plans are checked by unified-planning's sequential_plan_validator, an
implementation independent of our grounding and search. blocks-3op/pfile20
(20 blocks, 8800 ground actions, h_ff ~6 ms per state here) takes 3-9 s and is
left to ``hybrid bench search-pddl``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hybrid.errors import InputError
from hybrid.search import Limits, SearchProblem, make_strategy
from hybrid.search.corpus import find_problems, load_corpus_task
from hybrid.search.pddl import up_plan, validate_plan

CORPUS = Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "pddl"
PROBLEMS = {p.name: p for p in find_problems(CORPUS)}
BENCH_ONLY = {"classical-domains/blocks-3op/pfile20"}
IN_TESTS = sorted(set(PROBLEMS) - BENCH_ONLY)

pytestmark = pytest.mark.skipif(not PROBLEMS, reason="PDDL corpus ../shared/corpus/pddl absent")

_TASKS: dict[str, object] = {}


def _task(name):
    if name not in _TASKS:
        _TASKS[name] = load_corpus_task(PROBLEMS[name])[0]
    return _TASKS[name]


def _backend(task):
    from hybrid.lgp import SymbolicBackend

    return SymbolicBackend(task)


def _replay_reaches_goal(task, skeleton):
    s = task.init
    for a in skeleton:
        assert a in task.applicable(s)
        s = task.successor(s, a)
    return task.is_goal(s)


def test_corpus_has_blocks_and_hanoi():
    names = " ".join(PROBLEMS)
    assert "hanoi/pfile6" in names and "probBLOCKS-10-0" in names and "tm-sussman" in names
    assert len(PROBLEMS) >= 20


@pytest.mark.parametrize("name", IN_TESTS)
def test_best_first_plans_validate(name):
    task = _task(name)
    res = make_strategy("best-first").search(
        SearchProblem(task, _backend(task), Limits(time_limit=30)))
    assert res.stop_reason == "goal-found", res.summary()
    assert res.options["heuristic"] == "ff"  # auto -> goal-directed for plain PDDL
    assert _replay_reaches_goal(task, res.best_skeleton)
    check = validate_plan(task, res.best_skeleton)
    assert check.valid, check.reason
    assert res.best.score == -len(res.best_skeleton)  # unit costs


@pytest.mark.parametrize("name", IN_TESTS)
def test_beam_plans_validate(name):
    task = _task(name)
    res = make_strategy("beam").search(SearchProblem(task, _backend(task), Limits(time_limit=30)))
    assert res.stop_reason == "goal-found", res.summary()
    assert validate_plan(task, res.best_skeleton).valid


@pytest.mark.parametrize("n", [1, 3, 4])
def test_uniform_cost_search_finds_the_optimal_hanoi_plan(n):
    """Blind A* (uniform cost) is optimal; hanoi's optimum is 2^n - 1 moves."""
    task = _task(f"classical-domains/hanoi/pfile{n}")
    res = make_strategy("best-first", ["heuristic=blind", "greedy=false"]).search(
        SearchProblem(task, _backend(task)))
    assert len(res.best_skeleton) == 2 ** n - 1
    assert validate_plan(task, res.best_skeleton).valid


def test_lazy_and_weighted_variants_validate():
    task = _task("classical-domains/blocks/probBLOCKS-8-0")
    for opts in (["lazy=true"], ["greedy=false", "weight=3"], ["heuristic=add"]):
        res = make_strategy("best-first", opts).search(SearchProblem(task, _backend(task)))
        assert validate_plan(task, res.best_skeleton).valid, opts


def test_validator_rejects_a_broken_plan():
    task = _task("tmkit/sussman-anomaly")
    res = make_strategy("best-first").search(SearchProblem(task, _backend(task)))
    sk = res.best_skeleton
    assert validate_plan(task, sk).valid
    assert not validate_plan(task, sk[:-1]).valid  # goal not reached
    assert not validate_plan(task, sk[1:]).valid  # first action skipped: inapplicable
    plan = up_plan(task, sk)
    assert [str(a.action.name) for a in plan.actions] == [
        task.action_name(a)[1:-1].split()[0] for a in sk]


def test_empty_goal_is_the_empty_plan():
    task = _task("classical-domains/blocks-3op/pfile1")  # (:goal (and))
    for name in ("best-first", "beam", "mcts"):
        res = make_strategy(name).search(SearchProblem(task, _backend(task)))
        assert res.best_skeleton == () and validate_plan(task, ()).valid


def test_mcts_on_a_tiny_pddl_problem():
    task = _task("tmkit/sussman-anomaly")
    res = make_strategy("mcts", ["rollouts=300"]).search(
        SearchProblem(task, _backend(task), Limits(seed=0, max_depth=30)))
    assert res.found and validate_plan(task, res.best_skeleton).valid
    assert res.stop_reason == "iterations"


def test_unknown_action_name_is_an_input_error():
    task = _task("tmkit/sussman-anomaly")

    class Renamed:
        up_problem = task.up_problem

        def action_name(self, a):
            return "(teleport a b)"

    with pytest.raises(InputError, match="teleport"):
        up_plan(Renamed(), [0])


def test_bench_search_pddl_rows(tmp_path):
    import json

    from hybrid.bench import load, parse_args
    from hybrid.cli import main

    mod = load("search-pddl")
    args = parse_args(mod, ["--corpus", str(CORPUS), "--filter", "tmkit/sussman", "--time-limit", "30"])
    all_rows = mod.run(args)
    rows = [r for r in all_rows if r["domain"] != "summary"]
    assert [r["strategy"] for r in rows] == ["best-first", "beam"]
    summary = [r for r in all_rows if r["domain"] == "summary"]
    assert [(r["strategy"], r["solved"]) for r in summary] == [("best-first", 1), ("beam", 1)]
    for r in rows:
        assert set(mod.COLUMNS) <= set(r)
        assert r["valid"] and r["plan_length"] == 6  # the Sussman anomaly needs 6 moves
        if r["fd_plan_length"] is not None:  # Fast Downward installed
            assert r["fd_plan_length"] >= 6 and r["fd_time_s"] > 0
    out = tmp_path / "rows.json"
    assert main(["bench", "search-pddl", "--corpus", str(CORPUS), "--filter", "hanoi/pfile1",
                 "--no-fd", "--json", str(out)]) == 0
    assert json.loads(out.read_text())[0]["plan_length"] == 1
    assert main(["bench", "search-pddl", "--strategies", "nope"]) == 2
