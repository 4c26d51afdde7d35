"""Strategy registry (entry points, explicit registration) and typed options."""

from __future__ import annotations

import textwrap
from importlib.metadata import EntryPoint

import pytest
from search_fakes import ScoreBackend, TreeTask, weight_score

from hybrid.errors import InputError, PluginError
from hybrid.plugins import STRATEGIES, Registry, describe_options, parse_options
from hybrid.search import (
    Limits,
    SearchProblem,
    available_strategies,
    get_strategy,
    make_strategy,
)
from hybrid.search.mcts import MCTS, MCTSOptions


def StrategyRegistry(entry_points=None):  # a registry with only these entry points
    return Registry(STRATEGIES, builtins={} if entry_points else None, entry_points=entry_points)


def test_builtin_strategies_are_listed():
    names = available_strategies()
    assert {"mcts", "best-first", "beam"} <= set(names)
    assert "mcts-parallel" in names and names == sorted(names)
    assert get_strategy("mcts") is MCTS
    assert get_strategy("best-first").__name__ == "BestFirst"


def test_unknown_strategy_lists_the_available_ones():
    with pytest.raises(PluginError) as ei:
        get_strategy("no-such-search")
    msg = str(ei.value)
    assert "no-such-search" in msg
    for name in ("mcts", "best-first", "beam"):
        assert name in msg


THIRD_PARTY = '''
from dataclasses import dataclass
from hybrid.search import Strategy, SearchContext

@dataclass
class Opts:
    depth: int = 2

class FirstChild(Strategy):
    """Always takes action 0: a strategy a third party ships in its own package."""
    name = "first-child"
    Options = Opts

    def search(self, problem):
        ctx = SearchContext(problem, self.name)
        node = ctx.root()
        while node.depth < self.options.depth and not node.is_terminal:
            node = node.transition(0)
            ctx.expanded += 1
        ctx.evaluate_node(node)
        return ctx.result("done", self.options_dict())
'''


def test_third_party_strategy_through_a_fake_entry_point(tmp_path, monkeypatch):
    (tmp_path / "third_party_search.py").write_text(textwrap.dedent(THIRD_PARTY))
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = EntryPoint(name="first-child", value="third_party_search:FirstChild",
                    group="hybrid.search")
    reg = StrategyRegistry(entry_points=lambda: [ep])
    assert reg.names() == ["first-child"]
    strat = make_strategy("first-child", ["depth=3"], registry=reg)
    task = TreeTask(3, 5)
    res = strat.search(SearchProblem(task, ScoreBackend(weight_score(3, 5))))
    assert res.best_skeleton == (0, 0, 0)
    assert res.strategy == "first-child" and res.stop_reason == "done"
    with pytest.raises(PluginError, match="available: first-child"):
        reg.get("mcts")


def test_explicit_registration_beside_installed_ones():
    reg = StrategyRegistry()

    class Mine(MCTS):
        name = "mine"

    reg.register("mine", Mine)
    assert {"mine", "mcts", "beam", "best-first"} <= set(reg.names())
    assert reg.get("mine") is Mine
    with pytest.raises(PluginError, match="already registered"):
        reg.register("mcts", Mine)
    with pytest.raises(PluginError, match="search"):
        reg.register("bad", object())  # type: ignore[arg-type]


def test_broken_plugin_is_a_plugin_error_not_a_traceback():
    ep = EntryPoint(name="broken", value="no_such_module_xyz:Thing", group="hybrid.search")
    reg = StrategyRegistry(entry_points=lambda: [ep])
    with pytest.raises(PluginError, match="broken.*no_such_module_xyz:Thing.*cannot be loaded"):
        reg.get("broken")


def test_options_from_strings_are_typed():
    s = make_strategy("mcts", ["rollouts=7", "c=0.5", "backup=max", "max-depth=none"])
    assert isinstance(s.options, MCTSOptions)
    o = s.options
    assert (o.rollouts, o.c, o.backup, o.max_depth) == (7, 0.5, "max", None)
    b = make_strategy("best-first", ["greedy=false", "weight=2"])
    assert b.options.greedy is False and b.options.weight == 2.0
    assert make_strategy("beam", {"width": 3}).options.width == 3


@pytest.mark.parametrize("items, words", [
    (["nope=1"], ["unknown option 'nope'", "rollouts", "node_cap"]),
    (["rollouts=abc"], ["rollouts", "integer"]),
    (["c=fast"], ["'c'", "number"]),
    (["backup=median"], ["backup", "'mean'", "'max'"]),
    (["rollouts"], ["key=value"]),
    (["rollouts=0"], ["rollouts", ">= 1"]),
    (["max_depth=1.5"], ["max_depth", "integer"]),
])
def test_bad_options_are_input_errors(items, words):
    with pytest.raises(InputError) as ei:
        parse_options(MCTSOptions, items, owner="search strategy 'mcts'")
    msg = str(ei.value)
    for w in words:
        assert w in msg, msg
    assert ei.value.field is not None


def test_bool_option_rejects_garbage_and_describe_lists_all():
    with pytest.raises(InputError, match="boolean"):
        make_strategy("best-first", ["greedy=maybe"])
    lines = describe_options(MCTSOptions)
    assert len(lines) == len(MCTSOptions.__dataclass_fields__)
    assert any(line.startswith("rollouts (an integer or one of 'auto' or none, default 'auto')")
               for line in lines)


def test_limits_are_checked():
    with pytest.raises(InputError, match="time limit"):
        Limits(time_limit=0)
    with pytest.raises(InputError, match="top_k"):
        Limits(top_k=0)
