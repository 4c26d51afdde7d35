"""Objective plugins: entry points, explicit registration, options, errors."""

from __future__ import annotations

import sys

import pytest

from hybrid.errors import PluginError
from hybrid.objectives import Objective, ObjectiveRegistry, available_objectives, get_objective


def test_builtins_are_available_and_satisfy_the_protocol():
    assert {"tower", "cup-height"} <= set(available_objectives())
    for name in ("tower", "cup-height"):
        obj = get_objective(name)
        assert isinstance(obj, Objective) and obj.name == name


def test_third_party_entry_points_are_read():
    from importlib.metadata import EntryPoint

    from hybrid.plugins import OBJECTIVES, Registry

    ep = EntryPoint(name="my", value="tests.objectives.lazy_plugin:MyObjective",
                    group="hybrid.objectives")
    reg = Registry(OBJECTIVES, entry_points=lambda: [ep])
    assert {"my", "tower", "cup-height"} <= set(reg.names())


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(PluginError) as exc:
        get_objective("tallest")
    msg = str(exc.value)
    assert "tallest" in msg and "tower" in msg and "cup-height" in msg


def test_explicit_registration_is_lazy():
    reg = ObjectiveRegistry(use_entry_points=False)
    reg.register("my", "tests.objectives.lazy_plugin:MyObjective")
    assert "tests.objectives.lazy_plugin" not in sys.modules
    assert "my" in reg.available()
    obj = reg.create("my", {"weight": "2.5"})
    assert obj.weight == 2.5 and "tests.objectives.lazy_plugin" in sys.modules
    reg.register("fn", lambda **kw: ("made", kw))
    assert reg.create("fn", {"a": 1}) == ("made", {"a": 1})


def test_broken_plugin_is_a_plugin_error():
    reg = ObjectiveRegistry(use_entry_points=False)
    reg.register("broken", "tests.objectives.no_such_module:X")
    with pytest.raises(PluginError, match="'broken'.*no_such_module.*cannot be loaded"):
        reg.create("broken")


def test_options_are_parsed_and_checked():
    obj = get_objective("tower", {"spread-below": "0.5", "separation": "false"})
    assert obj.params.spread_below == 0.5 and obj.params.separation is False
    with pytest.raises(PluginError, match="unknown option 'heigth'.*height_weight") as ei:
        get_objective("tower", {"heigth": "1"})
    assert ei.value.field == "--objective-opt"
    with pytest.raises(PluginError, match="spread_below.*expected a number, got 'wide'"):
        get_objective("tower", {"spread_below": "wide"})
