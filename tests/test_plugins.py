"""hybrid.plugins: one registry for strategies, objectives, backends and instance
generators; the duplicate rule; import failures; the one option parser; and the
objective a domain declares."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import pytest

from hybrid.errors import InputError, PluginError
from hybrid.plugins import (
    BACKENDS,
    BUILTINS,
    OBJECTIVES,
    STRATEGIES,
    Registry,
    backends,
    instances,
    objectives,
    parse_options,
    strategies,
)

REPO = Path(__file__).resolve().parents[1]


def _ep(name, value, dist):
    """An entry point as importlib.metadata gives it (name, value, its distribution)."""
    return SimpleNamespace(name=name, value=value,
                           dist=None if dist is None else SimpleNamespace(metadata={"Name": dist}))


def test_every_builtin_loads_and_each_kind_lists_its_own():
    for reg, group in ((strategies(), "hybrid.search"), (objectives(), "hybrid.objectives"),
                       (backends(), "hybrid.backends"), (instances(), "hybrid.instances")):
        assert set(BUILTINS[group]) <= set(reg.names())
        for name in BUILTINS[group]:
            assert reg.get(name) is not None
    assert strategies().get("mcts-parallel").__module__ == "hybrid.search.mcts_parallel"


def test_stale_metadata_of_this_distribution_is_ignored():
    """A source checkout installed before a plugin moved: the builtin list wins."""
    stale = _ep("mcts-parallel", "hybrid.scale.parallel:ParallelMCTS", "hybrid")
    reg = Registry(STRATEGIES, entry_points=lambda: [stale])
    assert reg.entry("mcts-parallel").source == "builtin"
    assert reg.get("mcts-parallel").__name__ == "ParallelMCTS"


def test_a_third_party_entry_point_with_a_builtins_name_is_refused_naming_both():
    clash = _ep("tower", "their_pkg.obj:Tower", "their-pkg")
    ok = _ep("wide", "their_pkg.obj:Wide", "their-pkg")
    reg = Registry(OBJECTIVES, entry_points=lambda: [clash, ok])
    with pytest.raises(PluginError) as ei:
        reg.get("tower")
    msg = str(ei.value)
    assert "declared twice" in msg and "builtin 'hybrid.objectives.tower:TowerObjective'" in msg
    assert "entry point of their-pkg 'their_pkg.obj:Tower'" in msg
    assert "tower" not in reg.names() and "wide" in reg.names() and "cup-height" in reg.names()


def test_two_third_party_entry_points_for_one_name():
    a = _ep("greedy", "a_pkg:Greedy", "a-pkg")
    same = _ep("greedy", "a_pkg:Greedy", "a-pkg")  # one distribution seen twice on sys.path
    b = _ep("greedy", "b_pkg:Greedy", "b-pkg")
    assert "greedy" in Registry(STRATEGIES, entry_points=lambda: [a, same]).names()
    reg = Registry(STRATEGIES, entry_points=lambda: [a, b])
    with pytest.raises(PluginError, match="a-pkg 'a_pkg:Greedy' and entry point of b-pkg"):
        reg.get("greedy")


def test_import_failures_name_the_entry_and_the_cause(tmp_path, monkeypatch):
    (tmp_path / "raises_at_import.py").write_text("raise ValueError('bad config')\n")
    (tmp_path / "fine_module.py").write_text("class Thing:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = Registry(BACKENDS, builtins={}, entry_points=lambda: [
        _ep("boom", "raises_at_import:X", "p"), _ep("gone", "no_such_mod_xyz:X", "p"),
        _ep("typo", "fine_module:Thign", "p")])
    with pytest.raises(PluginError, match=r"backend 'boom' \(entry point of p "
                       r"'raises_at_import:X'\) failed while importing.*ValueError: bad config"):
        reg.get("boom")
    with pytest.raises(PluginError, match="'gone'.*cannot be loaded: ModuleNotFoundError"):
        reg.get("gone")
    with pytest.raises(PluginError, match="no attribute 'Thign'"):
        reg.get("typo")
    assert isinstance(PluginError("x"), InputError)  # the CLI exits 2


def test_unknown_names_list_the_known_ones():
    with pytest.raises(PluginError) as ei:
        backends().get("gpu")
    assert "unknown backend 'gpu'; available: default, symbolic" in str(ei.value)


def test_register_refuses_another_target_unless_replaced():
    reg = Registry(OBJECTIVES, entry_points=lambda: ())

    def mine(**kw):
        return kw

    reg.register("mine", mine)
    reg.register("mine", mine)  # the same again: nothing to refuse
    with pytest.raises(PluginError, match="already registered"):
        reg.register("mine", lambda **kw: kw)
    with pytest.raises(PluginError, match="'tower' is already registered.*builtin"):
        reg.register("tower", mine)
    reg.register("tower", mine, replace=True)
    assert reg.get("tower") is mine
    reg.register("lazy", "tests.objectives.lazy_plugin:MyObjective")
    assert reg.get("lazy").__name__ == "MyObjective"


@dataclass
class _Opts:
    n: int = 1
    w: float = 0.5
    mode: str = "a"
    on: bool = False
    cap: int | None = field(default=None)


def test_one_option_parser_for_every_kind():
    o = parse_options(_Opts, ["n=3", "w=2", "on=yes", "cap=none", "mode=b"], owner="x")
    assert (o.n, o.w, o.on, o.cap, o.mode) == (3, 2.0, True, None, "b")
    assert parse_options(_Opts, {"cap": "4"}).cap == 4
    with pytest.raises(PluginError, match="unknown option 'm' for x; valid options: cap, mode, "
                       "n, on, w") as ei:
        parse_options(_Opts, ["m=1"], owner="x", field_name="--objective-opt")
    assert ei.value.field == "--objective-opt"
    with pytest.raises(PluginError, match="option 'w' of x: expected a number, got NaN"):
        parse_options(_Opts, ["w=nan"], owner="x")
    with pytest.raises(PluginError, match="key=value"):
        parse_options(_Opts, ["n"], owner="x")


# ----------------------------------------------------------------- declared objectives

def _domain_with(tmp_path, extra: str) -> Path:
    text = (REPO / "pddl/tower/domain.pddl").read_text()
    text = text.replace(";; hybrid: objective tower\n", extra)
    d = tmp_path / "domain.pddl"
    d.write_text(text)
    return d


def test_the_objective_comes_from_the_domain_or_the_fallback(tmp_path):
    import hybrid

    tower = hybrid.load(REPO / "pddl/tower/domain.pddl", REPO / "pddl/tower/tower-3.pddl",
                        scene=REPO / "geometry/tower-3.yaml")
    assert tower.objective_name == "tower"
    cup = hybrid.load(REPO / "pddl/cup/domain.pddl", REPO / "pddl/cup/cup-3.pddl",
                      scene=REPO / "geometry/cup-3.yaml")
    assert cup.objective_name == "cup-height"
    named = hybrid.load(REPO / "pddl/cup/domain.pddl", REPO / "pddl/cup/cup-3.pddl",
                        scene=REPO / "geometry/cup-3.yaml", objective="tower")
    assert named.objective_name == "tower"
    # undeclared (blocksworld, the shared cases): the goal, reached by the cheapest plan
    bw = hybrid.load(REPO / "pddl/blocksworld/domain.pddl", REPO / "pddl/blocksworld/blocks-3.pddl",
                     scene=REPO / "geometry/blocks-3.yaml")
    assert bw.task.extension.objective is None and bw.objective_name == "goal"
    plain = hybrid.load(REPO / "pddl/blocksworld/domain.pddl",
                        REPO / "pddl/blocksworld/blocks-3.pddl")
    assert plain.objective is None and plain.objective_name is None
    undeclared = _domain_with(tmp_path, "")
    t = hybrid.load(undeclared, REPO / "pddl/tower/tower-3.pddl", scene=REPO / "geometry/tower-3.yaml")
    assert t.objective_name == "goal"


def test_a_bad_objective_declaration_is_located(tmp_path):
    import hybrid
    from hybrid.errors import PDDLError

    d = _domain_with(tmp_path, ";; hybrid: objective tallest\n")
    with pytest.raises(PluginError) as ei:
        hybrid.load(d, REPO / "pddl/tower/tower-3.pddl", scene=REPO / "geometry/tower-3.yaml")
    e = ei.value
    assert e.file == d and e.line == 16 and "tallest" in e.message and "cup-height" in e.message
    d = _domain_with(tmp_path, ";; hybrid: objective tower\n;; hybrid: objective cup-height\n")
    with pytest.raises(PDDLError, match="second ';; hybrid: objective'.*line 16") as ei:
        hybrid.load(d, REPO / "pddl/tower/tower-3.pddl")
    assert ei.value.line == 17
    d = _domain_with(tmp_path, ";; hybrid: objective\n")
    with pytest.raises(PDDLError, match="exactly one name \\(an objective name\\)"):
        hybrid.load(d, REPO / "pddl/tower/tower-3.pddl")


def test_the_readme_first_command_still_plans_the_tower(tmp_path):
    from hybrid.cli import main

    out = tmp_path / "r.json"
    assert main(["plan", "pddl/tower/domain.pddl", "pddl/tower/tower-6-s0.pddl", "--scene",
                 "geometry/tower-6-s0.yaml", "--levels", "end", "--search-opt", "rollouts=5",
                 "--json", str(out), "--quiet"]) in (0, 1)
    import json

    assert json.loads(out.read_text())["inputs"]["objective"] == "tower"

