"""cup-height: reward from the cup's contact height; a held cup is not admissible."""

from __future__ import annotations

import pytest

from hybrid.errors import InputError
from hybrid.lgp.level1.geometry import Body
from hybrid.lgp.level1.solve import Level1Options, solve_end_state
from hybrid.objectives import get_objective

from .helpers import board, check_poses, cyl, structure, table


def _geo():
    cup = Body.cylinder("mug", 0.04, 0.1, (-1.0, 0.5, 0.65), shape="cup")
    return {b.name: b for b in (table(), cyl("c1", 0), board("b1", 0.3, 0.3, 1), cup)}


def test_cup_on_a_board_on_a_cylinder():
    geo = _geo()
    ks = structure({"c1": ("target",), "b1": ("c1",), "mug": ("b1",)})
    res = solve_end_state(ks, geo, get_objective("cup-height"), Level1Options())
    assert res.feasible
    z_base = table().top_z + 0.2 + 0.02
    assert res.reward == pytest.approx(10 * z_base)
    assert res.poses["mug"][2] == pytest.approx(z_base + 0.05)
    assert check_poses(ks, geo, res.poses) == []
    # directly on the table: lower
    low = solve_end_state(structure({"mug": ("target",)}), geo, get_objective("cup-height"))
    assert low.feasible and low.score < res.score


def test_cup_never_placed_keeps_its_height_and_held_cup_is_infeasible():
    geo = _geo()
    obj = get_objective("cup-height", {"height_weight": "100"})
    r = solve_end_state(structure({"c1": ("target",)}), geo, obj)
    assert r.reward == pytest.approx(100 * (0.65 - 0.05))
    held = solve_end_state(structure({"c1": ("target",)}, held="mug", movable={"c1", "mug"}), geo, obj)
    assert not held.feasible and "held" in held.status and held.score == float("-inf")


def test_cup_name_errors():
    geo = _geo()
    with pytest.raises(InputError, match="no object 'cupx'"):
        solve_end_state(structure({}), geo, get_objective("cup-height", {"cup": "cupx"}))
    geo2 = {k: v for k, v in geo.items() if k != "mug"}
    with pytest.raises(InputError, match="exactly one cup"):
        solve_end_state(structure({}), geo2, get_objective("cup-height"))
