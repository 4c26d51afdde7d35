"""Level 1 keeps placed objects clear of what stands still (hybrid.lgp.level1.obstacles):
fixed objects and the movable ones the plan never places.

The rows' Jacobian against finite differences, their value against fcl's distance
where a face is nearest, which pairs count (height overlap, not what an object rests
on, a container's outer envelope, within reach), and end to end: a post in the middle
of a table, fixed or movable but never touched, where level 1's optimum without the
rows puts a box into it, with the rows clear of it and a full path that validates.
"""

from __future__ import annotations

from pathlib import Path

import fcl
import numpy as np
import pytest

from hybrid.lgp.level1.geometry import geometry_from_scene
from hybrid.lgp.level1.obstacles import OBSTACLE_CLEARANCE, ObstacleBlock, obstacle_pairs
from hybrid.lgp.level1.space import build_space
from hybrid.symbolic.kinematics import KinematicStructure
from hybrid.world import load_scene

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/shelf/domain.pddl"

SCENE = """robot: default
objects:
  table: {shape: box, size: [1.2, 1.2, 0.04], position: [0.0, 0.0, 0.58], fixed: true}
  wall:  {shape: box, size: [0.05, 0.6, 0.3], position: [0.3, 0.0, 0.75], yaw: 0.3, fixed: true}
  pole:  {shape: cylinder, size: [0.04, 0.3], position: [-0.3, 0.3, 0.75], fixed: true}
  bin:   {shape: bin, size: [0.2, 0.2, 0.08], position: [-0.3, -0.3, 0.64], fixed: true}
  shelf: {shape: box, size: [0.3, 0.3, 0.02], position: [0.0, 0.45, 1.2], fixed: true}
  k1: {shape: box, size: [0.06, 0.08, 0.1], position: [0.0, -0.2, 0.65]}
  c1: {shape: cylinder, size: [0.03, 0.1], position: [0.1, -0.4, 0.65]}
  k2: {shape: box, size: [0.04, 0.04, 0.04], position: [-0.3, -0.3, 0.63]}
  k3: {shape: box, size: [0.03, 0.03, 0.03], position: [0.3, -0.4, 0.615]}
"""


def _space(tmp_path):
    p = tmp_path / "scene.yaml"
    p.write_text(SCENE)
    sc = load_scene(p)
    st = KinematicStructure(supports={"k1": ("table",), "c1": ("table",), "k2": ("bin",), "k3": ("k2",)},
                            held=None, movable=frozenset({"k1", "c1", "k2", "k3"}),
                            fixed=frozenset({"table", "bin"}))
    return sc, build_space(st, geometry_from_scene(sc))


def test_pairs_overlap_in_height_and_leave_out_what_an_object_rests_in(tmp_path):
    _, space = _space(tmp_path)
    a, bodies, env = obstacle_pairs(space)
    got = sorted((space.names[i], b.name) for i, b in zip(a.tolist(), bodies))
    # the table supports k1 and c1 and lies below k2's floor; the shelf is above them all;
    # k2 rests in the bin (its walls are the support rows' business), k3 on k2 in it too,
    # and neither can reach the wall or the pole from inside the bin (reach)
    assert got == [("c1", "bin"), ("c1", "pole"), ("c1", "wall"), ("k1", "bin"), ("k1", "pole"), ("k1", "wall")]
    k = [b.name for b in bodies].index("bin")
    assert env[k] == pytest.approx([0.1, 0.1, 0.6, 0.68])  # the bin's outer, not its floor


def test_jacobian_matches_finite_differences(tmp_path):
    _, space = _space(tmp_path)
    a, bodies, env = obstacle_pairs(space)
    blk = ObstacleBlock(a, bodies, env, space)
    rng = np.random.default_rng(1)
    for _ in range(20):
        P, yaw = space.initial_poses()
        P[:, :2] += rng.uniform(-0.45, 0.45, size=(space.n, 2))
        yaw = yaw + rng.uniform(-np.pi, np.pi, size=space.n)
        phi, J = blk.evaluate(P, yaw)
        J = J.reshape(-1, 3)
        num = np.zeros_like(J)
        h = 1e-7
        for c in range(3):
            for i in range(space.n):
                Pp, yp = P.copy(), yaw.copy()
                if c < 2:
                    Pp[i, c] += h
                else:
                    yp[i] += h
                rows = blk.obj == i
                num[rows, c] = (blk.evaluate(Pp, yp)[0] - phi)[rows] / h
        np.testing.assert_allclose(J, num, atol=2e-4 * blk.scale)


def test_row_is_the_fcl_gap_where_a_face_is_nearest(tmp_path):
    """A box beside the (turned) wall, square to it: the row is clearance - gap."""
    _, space = _space(tmp_path)
    a, bodies, env = obstacle_pairs(space)
    blk = ObstacleBlock(a, bodies, env, space)
    i = space.index["k1"]
    w = bodies[[b.name for b in bodies].index("wall")]
    u = np.array([np.cos(w.yaw), np.sin(w.yaw)])
    P, yaw = space.initial_poses()
    for gap in (0.1, 0.03, -0.01):
        P[i, :2] = np.asarray(w.position[:2]) + u * (0.025 + 0.03 + gap)  # k1's hx = 0.03 along u
        yaw[i] = w.yaw
        phi, _ = blk.evaluate(P, yaw)
        rows = (blk.obj == i) & np.array([bodies[p].name == "wall" for p in blk.pair])
        R = np.array([[np.cos(w.yaw), -np.sin(w.yaw), 0], [np.sin(w.yaw), np.cos(w.yaw), 0], [0, 0, 1]])
        ok = fcl.CollisionObject(fcl.Box(0.06, 0.08, 0.1), fcl.Transform(R, np.r_[P[i, :2], 0.65]))
        ow = fcl.CollisionObject(fcl.Box(0.05, 0.6, 0.3), fcl.Transform(R, np.asarray(w.position, float)))
        res = fcl.DistanceResult()
        d = fcl.distance(ok, ow, fcl.DistanceRequest(enable_signed_distance=True), res)
        assert phi[rows].max() / blk.scale == pytest.approx(OBSTACLE_CLEARANCE - d, abs=1e-6), gap
        assert d == pytest.approx(gap, abs=1e-6)


POST = """robot: default
objects:
  table: {shape: box, size: [0.6, 0.8, 0.04], position: [0.7, 0.0, 0.58], fixed: true}
  post: {shape: box, size: [0.1, 0.1, 0.3], position: [0.7, 0.0, 0.75], fixed: true}
  tray: {shape: box, size: [0.4, 0.4, 0.04], position: [0.2, -0.75, 0.58], fixed: true}
  k1: {shape: box, size: [0.06, 0.06, 0.1], position: [0.2, -0.75, 0.65]}
"""
PROBLEM = """(define (problem post) (:domain shelf)
  (:objects table tray - surface k1 - box)
  (:init (handempty) (on k1 tray))
  (:goal (on k1 table)))
"""


def test_level1_moves_a_box_off_the_post_its_optimum_would_put_it_into(tmp_path):
    import hybrid
    from hybrid.validation import validate

    scene, prob = tmp_path / "post.yaml", tmp_path / "post.pddl"
    scene.write_text(POST)
    prob.write_text(PROBLEM)
    # without the obstacle rows the centring term puts k1 at the table's centre: in the post
    blind = hybrid.plan(hybrid.load(DOMAIN, prob, scene=scene, objective_options={"obstacles": False}),
                        seed=0, levels="end")
    k1 = np.asarray(blind.to_json()["final_poses"]["k1"])
    assert np.abs(k1[:2] - [0.7, 0.0]).max() < 0.05
    res = validate(DOMAIN, prob, blind.to_json(), scene=scene)
    assert not res.valid and any("k1 and post interpenetrate" in r for r in res.reasons), res.reasons
    # with them (the default) k1 keeps the clearance from the post's face, and the path validates
    sol = hybrid.plan(hybrid.load(DOMAIN, prob, scene=scene), seed=0)
    rep = sol.to_json()
    assert sol.feasible and rep["levels"]["path"]["feasible"]
    k1 = np.asarray(rep["final_poses"]["k1"])
    gap = np.abs(k1[:2] - [0.7, 0.0]).max() - 0.05 - 0.03
    assert gap == pytest.approx(OBSTACLE_CLEARANCE, abs=1e-4)
    res = validate(DOMAIN, prob, rep, scene=scene)
    assert res.valid, res.reasons
    assert "path" in res.checks


def test_scenes_without_fixed_neighbours_get_no_rows():
    """The tower scenes' fixed objects are the tables things rest on or stand above:
    no pair, no block, level 1 unchanged."""
    from hybrid.lgp.level1.stable import StructureParams, stable_structure_blocks

    sc = load_scene(ROOT / "geometry/tower-6-s0.yaml")
    g = geometry_from_scene(sc)
    movable = frozenset(n for n in sc.objects if not sc.objects[n].fixed)
    st = KinematicStructure(supports={n: ("target",) for n in movable}, held=None, movable=movable,
                            fixed=frozenset(n for n in sc.objects if sc.objects[n].fixed))
    space = build_space(st, g)
    assert obstacle_pairs(space)[0].size == 0
    assert "obstacles" not in {b.name for b in stable_structure_blocks(space, StructureParams())}


def test_untouched_movable_objects_stand_still_as_obstacles(tmp_path):
    """k2 never placed (not movable in the end state, not held) stays where the scene
    has it: an obstacle to k1 beside it, at overlapping heights; but k3, placed ON
    k2 (a support, not an obstacle), is not kept from it, nor from the table below."""
    p = tmp_path / "scene.yaml"
    p.write_text(SCENE)
    g = geometry_from_scene(load_scene(p))
    st = KinematicStructure(supports={"k1": ("table",), "k2": ("table",), "k3": ("k2",), "c1": ("table",)},
                            held="c1", movable=frozenset({"k1", "k3"}), fixed=frozenset({"table", "bin"}))
    space = build_space(st, g)
    assert "k2" not in space.variables and space.index.get("k2") is not None  # a constant supporter
    a, bodies, _ = obstacle_pairs(space)
    got = sorted((space.names[i], b.name) for i, b in zip(a.tolist(), bodies))
    # c1 is held (picked, never placed: not movable, as in the tower domain): in the gripper,
    # no obstacle; k1 next to the standing k2 (0.6-0.66 against 0.6-0.7)
    assert ("k1", "k2") in got and not any(n == "k3" and o == "k2" for n, o in got)
    assert not any(o == "c1" for _, o in got) and not any(n == "c1" for n, _ in got)
    # without k3 on it, k2 is still standing (and so is nothing else in the space)
    st2 = KinematicStructure(supports={"k1": ("table",), "k2": ("table",)}, held=None,
                             movable=frozenset({"k1"}), fixed=frozenset({"table", "bin"}))
    sp2 = build_space(st2, g)
    a2, b2, _ = obstacle_pairs(sp2)
    assert ("k1", "k2") in {(sp2.names[i], b.name) for i, b in zip(a2.tolist(), b2)}


UNTOUCHED = """robot: default
objects:
  table: {shape: box, size: [0.6, 0.8, 0.04], position: [0.7, 0.0, 0.58], fixed: true}
  tray: {shape: box, size: [0.4, 0.4, 0.04], position: [0.2, -0.75, 0.58], fixed: true}
  post: {shape: box, size: [0.1, 0.1, 0.3], position: [0.7, 0.0, 0.75]}
  k1: {shape: box, size: [0.06, 0.06, 0.1], position: [0.2, -0.75, 0.65]}
"""
UNTOUCHED_PROBLEM = """(define (problem untouched) (:domain shelf)
  (:objects table tray - surface post k1 - box)
  (:init (handempty) (on k1 tray) (on post table))
  (:goal (on k1 table)))
"""


def test_level1_keeps_a_box_off_a_movable_post_the_plan_never_touches(tmp_path):
    import hybrid
    from hybrid.validation import validate

    scene, prob = tmp_path / "untouched.yaml", tmp_path / "untouched.pddl"
    scene.write_text(UNTOUCHED)
    prob.write_text(UNTOUCHED_PROBLEM)
    # without obstacle rows the centring term puts k1 at the table's centre: into the post,
    # which the plan never picks, so it stands there in the end state
    blind = hybrid.plan(hybrid.load(DOMAIN, prob, scene=scene, objective_options={"obstacles": False}),
                        seed=0, levels="end")
    rep = blind.to_json()
    assert [a for a in rep["plan"] if "post" in a] == []
    k1 = np.asarray(rep["final_poses"]["k1"])
    assert np.abs(k1[:2] - [0.7, 0.0]).max() < 0.05
    np.testing.assert_allclose(rep["final_poses"]["post"][:3], [0.7, 0.0, 0.75])
    res = validate(DOMAIN, prob, rep, scene=scene)
    assert not res.valid and any("k1 and post interpenetrate" in r for r in res.reasons), res.reasons
    # with them (the default) k1 keeps the clearance from the post's face, and the path validates
    sol = hybrid.plan(hybrid.load(DOMAIN, prob, scene=scene), seed=0)
    rep = sol.to_json()
    assert sol.feasible and rep["levels"]["path"]["feasible"]
    assert [a for a in rep["plan"] if "post" in a] == []
    k1 = np.asarray(rep["final_poses"]["k1"])
    gap = np.abs(k1[:2] - [0.7, 0.0]).max() - 0.05 - 0.03
    assert gap == pytest.approx(OBSTACLE_CLEARANCE, abs=1e-4)
    res = validate(DOMAIN, prob, rep, scene=scene)
    assert res.valid, res.reasons
    assert "path" in res.checks


def test_pieces_waiting_on_the_side_table_are_out_of_reach_of_the_target():
    """tower-6-s0 with two posts and a board built on the target table: the other pieces
    stand on the side table at the posts' heights, but the support rows keep the posts
    within the target's area, too far to meet them: no pair, the psi of before. The
    bound (reach) holds at the optimum."""
    from hybrid.lgp.level1.obstacles import reach, standing
    from hybrid.lgp.level1.solve import solve_end_state
    from hybrid.objectives.tower import TowerObjective

    sc = load_scene(ROOT / "geometry/tower-6-s0.yaml")
    g = geometry_from_scene(sc)
    st = KinematicStructure(supports={"c1": ("target",), "c2": ("target",), "b2": ("c1", "c2"),
                                      "b1": ("side",), "b3": ("side",), "b4": ("side",)},
                            held=None, movable=frozenset({"c1", "c2", "b2"}),
                            fixed=frozenset(n for n in sc.objects if sc.objects[n].fixed))
    space = build_space(st, g)
    assert {b.name for b in standing(space)} == {"side", "target", "b1", "b3", "b4"}
    assert obstacle_pairs(space)[0].size == 0
    res = solve_end_state(st, g, TowerObjective(), None)
    assert res.feasible, res.status
    anchor, rad = reach(space)
    for x in ("c1", "c2", "b2"):
        i = space.index[x]
        assert np.hypot(*(np.asarray(res.poses[x][:2]) - anchor[i])) <= rad[i] + 1e-6
    assert rad[space.index["b2"]] > rad[space.index["c1"]] > 0.0
