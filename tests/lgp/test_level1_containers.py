"""Level 1 puts an object *inside* a container's floor (a bin, a fixed cup).

The smaller-footprint rule of the support rows made the floor the inner region of a
support whenever the object was the wider one, so level 1 kept the bin's floor
inside the object (a tray over the bin's walls) and called it feasible; and the
author's ``|H - E|`` let a box turned the wrong way in a narrow bin hang over a wall
by ``E - H``. Here: the rows hold only for an object that fits, a structure with an
object that fits at no yaw is refused with a status that says so, and a box that
fits only turned is turned.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybrid.lgp.level1.geometry import BIN_CLEARANCE, Body, fits_inside, geometry_from_scene
from hybrid.lgp.level1.solve import solve_end_state
from hybrid.lgp.level1.space import build_space
from hybrid.lgp.level1.stable import StructureParams, stable_structure_blocks, support_pairs
from hybrid.objectives.goal import GoalObjective
from hybrid.symbolic.kinematics import KinematicStructure
from hybrid.world import load_scene

SCENE = """robot: default
objects:
  table: {shape: box, size: [1.0, 1.0, 0.04], position: [0.5, 0.0, 0.58], fixed: true}
  bin: {shape: bin, size: [0.2, 0.12, 0.08], wall: 0.01, position: [0.5, 0.2, 0.64], fixed: true}
  cup: {shape: cup, size: [0.08, 0.1], wall: 0.008, position: [0.5, -0.2, 0.65], fixed: true}
  wide: {shape: box, size: [0.16, 0.16, 0.05], position: [0.3, -0.3, 0.625]}
  long: {shape: box, size: [0.04, 0.1, 0.05], position: [0.7, -0.3, 0.625]}
  fat: {shape: cylinder, size: [0.06, 0.05], position: [0.3, 0.3, 0.625]}
  thin: {shape: cylinder, size: [0.02, 0.05], position: [0.7, 0.3, 0.625]}
"""


def _geo(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text(SCENE)
    return geometry_from_scene(load_scene(p))


def _structure(supports):
    return KinematicStructure(supports=supports, held=None, movable=frozenset(supports),
                              fixed=frozenset({"table", "bin", "cup"}))


def test_fits_inside_a_box_floor_at_some_yaw_and_a_round_floor_by_its_disc():
    floor = Body("bin", "bin", 0.065, 0.025, 0.01, (0, 0, 0), outer=(0.1, 0.06, 0.08))
    assert fits_inside(Body.box("a", 0.1, 0.04, 0.05), floor)  # as it stands
    assert fits_inside(Body.box("b", 0.04, 0.1, 0.05), floor)  # turned a quarter
    assert not fits_inside(Body.box("c", 0.06, 0.06, 0.05), floor)  # 0.03 > 0.025 at every yaw
    assert fits_inside(Body.cylinder("d", 0.025, 0.05), floor)
    assert not fits_inside(Body.cylinder("e", 0.026, 0.05), floor)
    disc = Body.cylinder("cup", 0.05, 0.008, shape="cup")
    assert fits_inside(Body.box("f", 0.07, 0.07, 0.05), disc)  # half diagonal 0.0495
    assert not fits_inside(Body.box("g", 0.072, 0.072, 0.05), disc)


def test_a_wide_object_is_the_inner_one_and_its_rows_fail(tmp_path):
    """The rows themselves, without the structural refusal: at the bin's centre a box
    wider than the floor violates them (before, the floor was the inner one, inside
    the box, and they held)."""
    geo = _geo(tmp_path)
    space = build_space(_structure({"wide": ("bin",)}), geo)
    inner, outer = support_pairs(space)
    assert [space.names[i] for i in inner] == ["wide"] and [space.names[o] for o in outer] == ["bin"]
    [support] = [b for b in stable_structure_blocks(space, StructureParams()) if b.name == "support"]
    P, yaw = space.initial_poses()
    P[space.index["wide"], :2] = geo["bin"].position[:2]
    for t in np.linspace(0.0, np.pi, 13):
        yaw[space.index["wide"]] = t
        phi, _ = support.evaluate(P, yaw)
        assert phi.max() > 0.5  # at least 0.055 m over the walls, times the scale 10


def test_a_box_turned_the_wrong_way_in_a_narrow_floor_violates_its_rows(tmp_path):
    """0.1 m along the bin's 0.05 m-wide floor: 0.025 m over (|H - E| held it at 0)."""
    geo = _geo(tmp_path)
    space = build_space(_structure({"long": ("bin",)}), geo)
    [support] = [b for b in stable_structure_blocks(space, StructureParams()) if b.name == "support"]
    P, yaw = space.initial_poses()
    P[space.index["long"], :2] = geo["bin"].position[:2]
    for t, over in ((0.0, 0.025), (0.5 * np.pi, -0.005)):
        yaw[space.index["long"]] = t
        phi, _ = support.evaluate(P, yaw)
        assert phi.max() / support.scale == pytest.approx(over, abs=1e-4)  # (|.| smoothed by 1e-3)


@pytest.mark.parametrize("obj, container, kind", [("wide", "bin", "bin"), ("fat", "cup", "cup")])
def test_an_object_that_fits_at_no_yaw_is_refused_at_once(tmp_path, obj, container, kind):
    geo = _geo(tmp_path)
    res = solve_end_state(_structure({obj: (container,)}), geo, GoalObjective(), None)
    assert not res.feasible and res.iterations == 0 and res.score == float("-inf")
    assert res.status.startswith(f"infeasible: does not fit: '{obj}'"), res.status
    assert f"inside the {kind} '{container}'" in res.status


def test_a_box_that_fits_only_turned_is_turned_inside_the_floor(tmp_path):
    geo = _geo(tmp_path)
    res = solve_end_state(_structure({"long": ("bin",)}), geo, GoalObjective(), None)
    assert res.feasible, res.status
    pose = np.asarray(res.poses["long"])
    w, z = pose[3], pose[6]
    yaw = 2.0 * math.atan2(z, w)
    assert abs(math.cos(yaw)) < 0.05  # a quarter turn (0.1 m along the bin's 0.2 m side)
    # inside the floor less the clearance: 0.2 / 2 - 0.01 - 0.025 = 0.065 along x, 0.025 along y
    b = geo["bin"]
    ex = 0.02 * abs(math.cos(yaw)) + 0.05 * abs(math.sin(yaw))
    ey = 0.02 * abs(math.sin(yaw)) + 0.05 * abs(math.cos(yaw))
    assert abs(pose[0] - b.position[0]) + ex <= 0.1 - 0.01 - BIN_CLEARANCE + 2e-3
    assert abs(pose[1] - b.position[1]) + ey <= 0.06 - 0.01 - BIN_CLEARANCE + 2e-3


def test_a_thin_cylinder_in_the_cup_is_feasible(tmp_path):
    res = solve_end_state(_structure({"thin": ("cup",)}), _geo(tmp_path), GoalObjective(), None)
    assert res.feasible, res.status
