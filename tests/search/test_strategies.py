"""Each strategy on fake problems whose optimum is known by brute force."""

from __future__ import annotations

import math
import time

import pytest
from search_fakes import ScoreBackend, TreeTask, brute_force_best, weight_score

from hybrid.search import Limits, SearchProblem, make_strategy
from hybrid.search.events import Expanded, Finished, NewBest, Pruned, Scored

# options under which each strategy enumerates a small tree completely
EXHAUSTIVE = {
    "mcts": ["rollouts=100000"],
    "best-first": [],
    "beam": ["width=1000"],
}


def _scores_of(task, score, feasible=None):
    return sorted((score(s) for s in task.all_states()
                   if task.is_goal(s) and (feasible is None or feasible(s))), reverse=True)


@pytest.mark.parametrize("name", sorted(EXHAUSTIVE))
def test_finds_optimum_without_goal(name):
    task = TreeTask(3, 4)
    score = weight_score(3, 4, seed=1)
    best = brute_force_best(task, score)
    res = make_strategy(name, EXHAUSTIVE[name]).search(
        SearchProblem(task, ScoreBackend(score), Limits(seed=0, top_k=5)))
    assert res.best_score == pytest.approx(best)
    assert score(res.best_skeleton) == pytest.approx(best)
    # the ranked candidates are the true top 5 (one per end state, best first)
    assert [c.score for c in res.candidates] == pytest.approx(_scores_of(task, score)[:5])
    assert len({c.skeleton for c in res.candidates}) == 5
    assert res.stop_reason in ("exhausted", "depth-limit")


def _even(s):
    return len(s) % 2 == 0  # like the tower's (handempty): stop only after a place


def _no_double_two(s):
    return all(not (a == 2 and b == 2) for a, b in zip(s, s[1:]))


@pytest.mark.parametrize("name", sorted(EXHAUSTIVE))
def test_finds_optimum_with_nonterminal_goal_and_infeasible_states(name):
    task = TreeTask(3, 6, goal=_even)
    score = weight_score(3, 6, seed=4)
    best = brute_force_best(task, score, _no_double_two)
    res = make_strategy(name, EXHAUSTIVE[name]).search(
        SearchProblem(task, ScoreBackend(score, _no_double_two), Limits(seed=2)))
    assert res.best_score == pytest.approx(best)
    assert _even(res.best_skeleton) and _no_double_two(res.best_skeleton)
    for c in res.candidates:
        assert c.end.feasible and _even(c.skeleton)


@pytest.mark.parametrize("name, opts", [
    ("best-first", ["heuristic=blind", "greedy=false"]),  # uniform cost: optimal
    ("beam", ["heuristic=blind", "width=100"]),
])
def test_symbolic_goal_without_backend(name, opts):
    target = (2, 0, 1)
    task = TreeTask(3, 6, goal=lambda s: s[-3:] == target)
    res = make_strategy(name, opts).search(SearchProblem(task, None, Limits()))
    assert res.stop_reason == "goal-found"
    assert res.best_skeleton == target
    assert res.best.feasible and res.best.score == -3.0
    assert res.plan(task) == ["(act a2)", "(act a0)", "(act a1)"]


def test_mcts_finds_a_good_sequence_in_a_big_tree_with_few_rollouts():
    """Not exhaustive: 300 rollouts in a 4^8 tree beat the mean of random sequences."""
    task = TreeTask(4, 8)
    score = weight_score(4, 8, seed=5)
    res = make_strategy("mcts", ["rollouts=300"]).search(
        SearchProblem(task, ScoreBackend(score), Limits(seed=0)))
    assert res.stop_reason == "iterations" and res.iterations == 300
    best = brute_force_best(TreeTask(4, 8), score)
    assert res.best_score > 0.6 * best  # the random-sequence mean is 0


@pytest.mark.parametrize("name", ["mcts", "best-first", "beam"])
def test_same_seed_same_result(name):
    task = TreeTask(4, 7)
    score = weight_score(4, 7, seed=3)
    opts = {"mcts": ["rollouts=150"], "best-first": ["max_expansions=60"],
            "beam": ["width=5"]}[name]

    def run(seed):
        trace = []
        res = make_strategy(name, opts).search(SearchProblem(
            task, ScoreBackend(score), Limits(seed=seed), observers=[trace.append]))
        return res, [e.skeleton for e in trace if isinstance(e, Scored)]

    (r1, t1), (r2, t2) = run(7), run(7)
    assert t1 == t2 and len(t1) > 10
    assert r1.best_skeleton == r2.best_skeleton
    assert [c.skeleton for c in r1.candidates] == [c.skeleton for c in r2.candidates]
    assert (r1.expanded, r1.evaluated, r1.generated) == (r2.expanded, r2.evaluated, r2.generated)
    if name == "mcts":
        assert run(8)[1] != t1  # the seed matters


def test_mcts_node_cap_bounds_the_tree():
    task = TreeTask(4, 6)
    res = make_strategy("mcts", ["rollouts=300", "node_cap=25"]).search(
        SearchProblem(task, ScoreBackend(weight_score(4, 6)), Limits(seed=1)))
    assert res.generated == 25  # the tree grew to the cap and no further
    assert res.iterations == 300  # rollouts went on from the frontier
    assert res.stop_reason == "iterations"


class SlowBackend(ScoreBackend):
    def end_state(self, skeleton):
        time.sleep(0.002)
        return super().end_state(skeleton)


@pytest.mark.parametrize("name, opts", [
    ("mcts", ["rollouts=100000000"]), ("best-first", []), ("beam", ["width=100000"])])
def test_time_limit_stops_the_search(name, opts):
    task = TreeTask(6, 12)  # ~2.6e9 sequences: only the clock can stop it
    res = make_strategy(name, opts).search(
        SearchProblem(task, SlowBackend(weight_score(6, 12)), Limits(time_limit=0.05)))
    assert res.stop_reason == "time-limit"
    assert res.found and res.evaluated >= 1
    # each call sleeps >= 2 ms, so at most 25 end before the 50 ms deadline and one
    # may be running at it: the clock is checked before every level-1 call
    assert res.evaluated <= 26


@pytest.mark.parametrize("name", ["mcts", "best-first", "beam"])
def test_max_evaluations(name):
    task = TreeTask(5, 8)
    backend = ScoreBackend(weight_score(5, 8))
    res = make_strategy(name, ["width=1000"] if name == "beam" else []).search(
        SearchProblem(task, backend, Limits(max_evaluations=37)))
    assert res.stop_reason == "max-evaluations"
    assert res.evaluated == backend.calls == 37


@pytest.mark.parametrize("name, opts", [
    ("mcts", ["rollouts=60"]), ("best-first", ["max_expansions=30"]), ("beam", ["width=3"])])
def test_events_reach_observers_and_nothing_prints(name, opts, capsys):
    task = TreeTask(3, 5)
    events = []
    res = make_strategy(name, opts).search(SearchProblem(
        task, ScoreBackend(weight_score(3, 5)), Limits(seed=0), observers=[events.append]))
    kinds = {e.kind for e in events}
    assert {"expanded", "scored", "new-best", "finished"} <= kinds
    if name == "beam":
        assert "pruned" in kinds  # width 3 drops children
    bests = [e for e in events if isinstance(e, NewBest)]
    assert all(a.score <= b.score for a, b in zip(bests, bests[1:]))
    assert bests[-1].skeleton == res.best_skeleton
    assert isinstance(events[-1], Finished) and events[-1].stop_reason == res.stop_reason
    assert sum(isinstance(e, Scored) for e in events) == res.evaluated
    assert sum(isinstance(e, Expanded) for e in events) == res.expanded
    assert all(isinstance(e.as_dict()["kind"], str) for e in events)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_best_first_prunes_duplicates_and_dead_ends_events():
    # two actions that commute reach the same state: the second path is a duplicate
    class Commuting(TreeTask):
        def successor(self, state, a):
            return tuple(sorted(state + (a,)))

    task = Commuting(2, 3)
    events = []
    res = make_strategy("best-first").search(SearchProblem(
        task, ScoreBackend(lambda s: -abs(sum(s) - 2)), Limits(), observers=[events.append]))
    assert any(isinstance(e, Pruned) and e.reason == "duplicate" for e in events)
    assert res.best_score == 0.0
    assert len({c.state for c in res.candidates}) == len(res.candidates)


def test_mcts_prefix_modes_and_backup_variants_run():
    task = TreeTask(3, 4)
    score = weight_score(3, 4, seed=1)
    best = brute_force_best(task, score)
    for opts in (["prefixes=all"], ["prefixes=last"], ["backup=max"], ["normalize=none"]):
        res = make_strategy("mcts", ["rollouts=100000"] + opts).search(
            SearchProblem(task, ScoreBackend(score), Limits(seed=0)))
        assert res.stop_reason == "exhausted"
        if opts != ["prefixes=last"]:  # last scores only complete sequences
            assert res.best_score == pytest.approx(best)
        else:
            assert len(res.best_skeleton) == 4
            assert res.best_score == pytest.approx(max(score(s) for s in task.all_states()
                                                       if len(s) == 4))
    assert math.isfinite(best)


@pytest.mark.parametrize("name, opts", [("best-first", ["max_expansions=1"]),
                                        ("beam", ["width=1", "max_depth=2"])])
def test_score_search_ranks_stopping_points_not_picks(name, opts):
    """With a non-terminal goal (stop only at even depth, like after a place), one
    expansion of the root scores all 9 two-step stopping points, never a one-step
    node (a pick), and takes the best of them."""
    task = TreeTask(3, 4, goal=_even)
    score = weight_score(3, 4, seed=6)
    events = []
    res = make_strategy(name, opts).search(SearchProblem(
        task, ScoreBackend(score), Limits(), observers=[events.append]))
    scored = [e.skeleton for e in events if isinstance(e, Scored)]
    assert all(len(s) % 2 == 0 for s in scored)
    assert sorted(s for s in scored if len(s) == 2) == [(a, b) for a in range(3) for b in range(3)]
    best2 = max(((a, b) for a in range(3) for b in range(3)), key=score)
    if name == "beam":  # the one kept node is the best 2-step point, and the run ends there
        assert res.best_skeleton in ((), best2)
        assert res.stop_reason == "depth-limit"
    else:
        assert res.stop_reason == "max-expansions"
        assert max(res.candidates, key=lambda c: len(c.skeleton)).skeleton == best2


def test_search_node_interface():
    from hybrid.search import SearchContext

    task = TreeTask(2, 2)
    backend = ScoreBackend(lambda s: float(sum(s)), feasible=lambda s: s != (1,))
    ctx = SearchContext(SearchProblem(task, backend, Limits(max_depth=2)), "manual")
    root = ctx.root()
    assert root.actions == (0, 1) and not root.is_terminal and root.skeleton == ()
    a = root.transition(1)
    assert root.transition(1) is a and ctx.generated == 2  # created once, reused
    assert a.skeleton == (1,) and a.depth == 1 and a.g == 1.0
    assert a.is_feasible and a.end is None  # not computed yet: unknown counts as feasible
    assert not a.compute().feasible and not a.is_feasible
    a.compute()
    assert backend.calls == 1  # computed once
    leaf = a.transition(0)
    assert leaf.is_terminal and leaf.is_complete and leaf.skeleton == (1, 0)
    assert leaf.compute().score == 1.0
    assert ctx.best.skeleton == (1, 0)  # the infeasible (1,) never became a candidate


def test_beam_widens_while_budget_is_left_until_nothing_is_dropped():
    task = TreeTask(3, 4)

    def score(sk):  # a greedy trap: action 0 pays first, action 1 pays later
        if not sk:
            return 0.0
        return (1.0 if sk[0] == 0 else 0.0) + (len(sk) - 1) * (1.0 if sk[0] == 1 else -0.5)

    best = brute_force_best(task, score)
    narrow = make_strategy("beam", ["width=1"])
    one = narrow.search(SearchProblem(task, ScoreBackend(score), Limits()))  # no budget
    assert one.options["passes"] == 1 and one.best_score < best  # a width-1 beam misses it
    backend = ScoreBackend(score)
    res = narrow.search(SearchProblem(task, backend, Limits(time_limit=600)))
    assert res.best_score == pytest.approx(best)
    assert res.stop_reason in ("depth-limit", "exhausted") and res.options["passes"] > 1
    assert res.options["last_width"] >= 27  # the widest layer had 27 nodes
    assert backend.calls == len(backend.seen)  # no end state asked twice across passes


def test_mcts_unlimited_rollouts_need_a_budget():
    from hybrid.errors import InputError

    task = TreeTask(4, 8)
    strat = make_strategy("mcts", ["rollouts=none"])
    with pytest.raises(InputError, match="time limit"):
        strat.search(SearchProblem(task, ScoreBackend(weight_score(4, 8))))
    res = strat.search(SearchProblem(task, ScoreBackend(weight_score(4, 8)),
                                     Limits(max_evaluations=500)))
    assert res.stop_reason == "max-evaluations" and res.iterations > 100


def test_mcts_by_default_searches_until_the_time_limit_and_100_rollouts_without_one():
    """The default (rollouts=auto): a time limit is used up (it used to stop after 100
    iterations, most of a 60 s budget unused); without one, 100 iterations as before."""
    task = TreeTask(4, 8)
    strat = make_strategy("mcts")
    res = strat.search(SearchProblem(task, ScoreBackend(weight_score(4, 8))))
    assert res.stop_reason == "iterations" and res.iterations == 100
    t0 = time.perf_counter()
    res = strat.search(SearchProblem(task, ScoreBackend(weight_score(4, 8)), Limits(time_limit=0.5)))
    assert res.stop_reason == "time-limit" and res.iterations > 100
    assert 0.45 < time.perf_counter() - t0 < 1.5
    assert res.options["rollouts"] == "auto"
    res = make_strategy("mcts", ["rollouts=50"]).search(
        SearchProblem(task, ScoreBackend(weight_score(4, 8)), Limits(time_limit=5)))
    assert res.stop_reason == "iterations" and res.iterations == 50  # explicit rollouts still win


def test_patience_stops_a_search_whose_best_no_longer_improves():
    """best-first on the 12-object tower keeps finding nothing better after its first
    seconds; with patience 1 s it stops long before its 19 s share, saying why."""
    from pathlib import Path

    import hybrid

    root = Path(__file__).resolve().parents[2]
    problem = hybrid.load(root / "pddl/tower/domain.pddl", root / "pddl/tower/tower-12-s0.pddl",
                          scene=root / "geometry/tower-12-s0.yaml")
    sol = hybrid.plan(problem, search="best-first", seed=0, time_limit=20, levels="end", patience=1.0)
    assert sol.stop_reason == "stagnated"
    assert sol.search["time_s"] < 15.0
    assert sol.end is not None and sol.end.feasible
    full = hybrid.plan(problem, search="best-first", seed=0, time_limit=4, levels="end")
    assert full.stop_reason == "time-limit"  # no patience by default without levels 2/3
