"""The cup as an open container: a floor disc and a ring of convex wall segments.

Signed distances of the parts are checked against closed forms and against trimesh
(an independent closest-point computation on the same solids); an object inside the
cup is clear of it and supported by its floor, one through the wall or on the rim is
caught; level 1 puts what rests in a fixed cup on its floor inside the wall; the
bundled demo plans a full path into the cup that ``hybrid validate`` accepts, and the
cup domain still raises its (movable) cup.
"""

from __future__ import annotations

import math
from pathlib import Path

import fcl
import numpy as np
import pytest

from hybrid.errors import SceneError
from hybrid.validation import check_configuration
from hybrid.world import load_scene
from hybrid.world.collision import pair_distance, scene_penetrations, shape_geometry
from hybrid.world.scene import CUP_SEGMENTS, cup_parts

ROOT = Path(__file__).resolve().parents[2]
TABLE = "  table: {shape: box, size: [1.0, 1.0, 0.04], position: [0.0, 0.0, 0.58], fixed: true}\n"
R_OUT, H, W = 0.08, 0.1, 0.008
CUP = f"  cup: {{shape: cup, size: [{R_OUT}, {H}], wall: {W}, position: [0.1, 0.0, 0.65], fixed: true}}\n"
A = math.pi / CUP_SEGMENTS  # half a segment's angle


def scene_of(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "scene.yaml"
    p.write_text("robot: default\nobjects:\n" + TABLE + body)
    return p


def _parts_at_origin():
    parts = cup_parts((R_OUT, H), W)
    return parts, [fcl.CollisionObject(shape_geometry(sh), fcl.Transform(sh.origin.R, sh.origin.t)) for sh in parts]


def _probe_distance(objs, c, r=1e-3) -> float:
    probe = fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(np.eye(3), np.asarray(c, float)))
    return min(pair_distance(o, probe)[0] for o in objs) + r


def test_parts_are_a_floor_and_a_ring_inside_the_closed_cylinder():
    parts, _ = _parts_at_origin()
    assert len(parts) == 1 + CUP_SEGMENTS
    assert parts[0].shape == "cylinder" and parts[0].size == (R_OUT, W)
    V = np.concatenate([sh.vertices @ sh.origin.R.T + sh.origin.t for sh in parts[1:]])
    rad = np.hypot(V[:, 0], V[:, 1])
    assert rad.max() == pytest.approx(R_OUT) and rad.min() == pytest.approx(R_OUT - W)
    assert V[:, 2].min() == pytest.approx(-H / 2 + W) and V[:, 2].max() == pytest.approx(H / 2)
    # each segment's box (size, origin) bounds its vertices: what box-based culling reads
    for sh in parts[1:]:
        assert np.all(np.abs(sh.vertices) <= np.asarray(sh.size) / 2 + 1e-12)


@pytest.mark.parametrize("where, point, expected", [
    # on the axis 2 cm under the rim: the inner chords (the inner polygon's apothem) are nearest
    ("cavity", (0.0, 0.0, H / 2 - 0.02), (R_OUT - W) * math.cos(A)),
    # 1 cm above the floor's top on the axis
    ("floor", (0.0, 0.0, -H / 2 + W + 0.01), 0.01),
    # outside, at a segment's mid-angle: its flat outer face
    ("face", (0.1 * math.cos(A), 0.1 * math.sin(A), 0.0), 0.1 - R_OUT * math.cos(A)),
    # outside, at a corner's angle (angle 0): the corner on the outer circle
    ("corner", (0.1, 0.0, 0.0), 0.1 - R_OUT),
    # under the floor
    ("below", (0.01, 0.02, -H / 2 - 0.03), 0.03),
    # above the rim on the axis: the inner top edge at the chord's middle
    ("above", (0.0, 0.0, H / 2 + 0.02), math.hypot((R_OUT - W) * math.cos(A), 0.02)),
])
def test_signed_distance_is_the_closed_form(where, point, expected):
    _, objs = _parts_at_origin()
    assert _probe_distance(objs, point) == pytest.approx(expected, abs=5e-5), where


def test_signed_distance_agrees_with_trimesh_closest_points():
    """fcl (GJK on each convex part) against trimesh's closest points on the same
    solids' surfaces, for random points outside every part."""
    import trimesh

    parts, objs = _parts_at_origin()
    meshes = []
    for sh in parts:
        if sh.shape == "cylinder":
            m = trimesh.creation.cylinder(radius=sh.size[0], height=sh.size[1], sections=512)
        else:
            m = trimesh.Trimesh(sh.vertices, sh.faces)
        m.apply_transform(np.r_[np.c_[sh.origin.R, sh.origin.t], [[0, 0, 0, 1]]])
        meshes.append(m)
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.12, -0.12, -0.09], [0.12, 0.12, 0.09], size=(60, 3))
    outside = np.all([~m.contains(pts) for m in meshes], axis=0)
    pts = pts[outside]
    assert len(pts) > 40
    ref = np.min([trimesh.proximity.closest_point(m, pts)[1] for m in meshes], axis=0)
    got = np.array([_probe_distance(objs, p) for p in pts])
    np.testing.assert_allclose(got, ref, atol=1e-4)


def test_object_inside_is_clear_and_rests_on_the_floor(tmp_path):
    inside = "  k: {shape: cylinder, size: [0.025, 0.16], position: [0.12, 0.01, 0.688]}\n"
    sc = load_scene(scene_of(tmp_path, CUP + inside))
    cup = sc.objects["cup"]
    assert cup.top_z == pytest.approx(0.608) and cup.half_xy == pytest.approx((R_OUT - W,) * 2)
    assert sc.supporter_of("k") == "cup"
    assert scene_penetrations(sc) == []
    reasons, info = check_configuration(sc, {})
    assert reasons == [] and info["supports"]["k"] == ["cup"]
    # its distance to the cup's parts: the floor (touching) and the wall (inner chord minus
    # the centre's offset along the nearest chord normal, minus its radius)
    kobj = fcl.CollisionObject(fcl.Cylinder(0.025, 0.16), fcl.Transform(np.eye(3), np.array([0.12, 0.01, 0.689])))
    walls = [fcl.CollisionObject(shape_geometry(sh), fcl.Transform(sh.origin.R, np.r_[0.1, 0, 0.65] + sh.origin.t))
             for sh in cup.parts()[1:]]
    ang = (2 * np.arange(CUP_SEGMENTS) + 1) * A
    off = np.array([0.02, 0.01])
    expected = ((R_OUT - W) * math.cos(A) - np.c_[np.cos(ang), np.sin(ang)] @ off).min() - 0.025
    assert min(pair_distance(w, kobj)[0] for w in walls) == pytest.approx(expected, abs=1e-4)


def test_object_through_the_wall_or_on_the_rim_is_caught(tmp_path):
    sc = load_scene(scene_of(tmp_path, CUP + "  k: {shape: cylinder, size: [0.025, 0.16], "
                                           "position: [0.12, 0.01, 0.688]}\n"))
    # 5 cm to +x: its side (0.195) is past the wall's inner face (~0.17)
    reasons, _ = check_configuration(sc, {"k": np.r_[0.17, 0.0, 0.688, 1, 0, 0, 0]})
    assert any("cup and k interpenetrate" in r for r in reasons), reasons
    # standing on the rim (z = 0.7) is not standing on the floor
    reasons, _ = check_configuration(sc, {"k": np.r_[0.1 + R_OUT - W / 2, 0.0, 0.78, 1, 0, 0, 0]})
    assert any("k floats" in r for r in reasons), reasons
    with pytest.raises(SceneError, match="interpenetrates"):
        load_scene(scene_of(tmp_path, CUP + "  k: {shape: cylinder, size: [0.025, 0.16], "
                                             "position: [0.17, 0.0, 0.688]}\n"))


@pytest.mark.parametrize("body, field", [
    ("  cup: {shape: cup, size: [0.04, 0.1], wall: 0.05, position: [0, 0, 0.65], fixed: true}\n", "objects.cup.wall"),
    ("  cup: {shape: cup, size: [0.04, 0.1], wall: 0.0, position: [0, 0, 0.65], fixed: true}\n", "objects.cup.wall"),
    ("  k: {shape: box, size: [0.1, 0.1, 0.1], wall: 0.01, position: [0, 0, 0.65]}\n", "objects.k.wall"),
])
def test_bad_wall_is_one_located_message(tmp_path, body, field):
    with pytest.raises(SceneError) as e:
        load_scene(scene_of(tmp_path, body))
    assert e.value.field == field, str(e.value)


def test_level1_fixed_cup_is_its_floor_movable_cup_its_closed_cylinder(tmp_path):
    from hybrid.komo.collisions import object_bodies
    from hybrid.lgp.level1.geometry import BIN_CLEARANCE, geometry_from_scene

    moving = "  mug: {shape: cup, size: [0.04, 0.1], position: [-0.3, 0.0, 0.65]}\n"
    sc = load_scene(scene_of(tmp_path, CUP + moving))
    g = geometry_from_scene(sc)
    floor = g["cup"]
    assert floor.hx == pytest.approx((R_OUT - W) * math.cos(A) - BIN_CLEARANCE)
    assert floor.top_z == pytest.approx(0.608) and floor.position[2] + floor.centre_dz == pytest.approx(0.65)
    assert floor.outer == (R_OUT, R_OUT, H)
    assert (g["mug"].hx, g["mug"].height, g["mug"].centre_dz) == (0.04, 0.1, 0.0)
    # KOMO: the fixed cup's parts, the movable one's closed cylinder
    fixed_bodies = object_bodies(sc.objects["cup"])
    assert len(fixed_bodies) == 1 + CUP_SEGMENTS and fixed_bodies[0].name == "cup"
    assert {b.part_of for b in fixed_bodies[1:]} == {"cup"}
    [mug] = object_bodies(sc.objects["mug"])
    assert (mug.shape, mug.size) == ("cylinder", (0.04, 0.1))


def test_nothing_goes_into_a_cup_that_moves(tmp_path):
    from hybrid.lgp.level1.geometry import geometry_from_scene
    from hybrid.lgp.level1.space import build_space
    from hybrid.symbolic.kinematics import KinematicStructure

    sc = load_scene(scene_of(tmp_path, "  mug: {shape: cup, size: [0.06, 0.1], position: [-0.3, 0.0, 0.65]}\n"
                                       "  k: {shape: cylinder, size: [0.02, 0.12], position: [0.3, 0.0, 0.66]}\n"))
    st = KinematicStructure(supports={"mug": ("table",), "k": ("mug",)}, held=None, movable=frozenset({"mug", "k"}),
                            fixed=frozenset({"table"}))
    space = build_space(st, geometry_from_scene(sc))
    assert space.mismatch == []  # the heights agree: it is the cup that refuses
    assert [label for label, _ in space.refusals] == ["into a movable container"]
    assert "which moves" in space.refusals[0][1]
    from hybrid.lgp.level1.solve import solve_end_state
    from hybrid.objectives.goal import GoalObjective

    res = solve_end_state(st, geometry_from_scene(sc), GoalObjective(), None)
    assert not res.feasible and res.iterations == 0 and res.score == float("-inf")
    assert res.status.startswith("infeasible: into a movable container: 'k' rests in the cup 'mug'"), res.status
    assert "height mismatch" not in res.status


def test_into_cup_demo_plans_a_path_that_validates():
    import hybrid
    from hybrid.validation import validate

    dom, prob = ROOT / "pddl/shelf/domain.pddl", ROOT / "pddl/shelf/into-cup.pddl"
    scene = ROOT / "geometry/into-cup.yaml"
    sol = hybrid.plan(hybrid.load(dom, prob, scene=scene), seed=0)
    rep = sol.to_json()
    assert sol.feasible and rep["levels"]["path"]["feasible"]
    k1, cup = np.asarray(rep["final_poses"]["k1"]), load_scene(scene).objects["cup"]
    assert np.hypot(*(k1[:2] - cup.position[:2])) <= (R_OUT - W) * math.cos(A) - 0.025 + 1e-6
    assert k1[2] == pytest.approx(cup.top_z + 0.08, abs=1e-6)  # on the floor, not the rim
    res = validate(dom, prob, rep, scene=scene)
    assert res.valid, res.reasons
    assert res.checks["final"]["supports"] == {"k1": ["cup"]}
    assert "path" in res.checks


def test_drawn_as_its_parts(tmp_path):
    from hybrid.viz.render import _object_faces

    sc = load_scene(ROOT / "geometry/into-cup.yaml")
    cup = sc.objects["cup"]
    faces = _object_faces(cup, cup.rotation, cup.position)
    # the floor's cylinder, then each segment's hull triangles, all inside the closed cylinder
    assert sum(1 for f in faces if len(f) == 3) >= CUP_SEGMENTS * len(cup.parts()[1].faces)
    V = np.concatenate(faces) - cup.position
    assert np.hypot(V[:, 0], V[:, 1]).max() <= R_OUT + 1e-9 and np.abs(V[:, 2]).max() <= H / 2 + 1e-9
    rr = pytest.importorskip("rerun")
    from hybrid.viz.rerun_log import RerunLogger

    log = RerunLogger(tmp_path / "x.rrd")
    log.log_scene(sc)
    assert log._ok
    del rr


def test_the_cup_domain_still_raises_its_cup_along_a_validated_path():
    """The cup domain's cup moves: planned as its closed cylinder, validated as its parts."""
    import hybrid
    from hybrid.validation import validate

    dom, prob, scene = ROOT / "pddl/cup/domain.pddl", ROOT / "pddl/cup/cup-3.pddl", ROOT / "geometry/cup-3.yaml"
    sol = hybrid.plan(hybrid.load(dom, prob, scene=scene), seed=0)
    rep = sol.to_json()
    assert sol.feasible and rep["levels"]["path"]["feasible"]
    assert rep["final_poses"]["cup"][2] > load_scene(scene).objects["cup"].position[2] + 0.05
    res = validate(dom, prob, rep, scene=scene)
    assert res.valid, res.reasons
    assert "path" in res.checks


def test_physics_simulates_the_parts_what_is_in_a_cup_stays_there(tmp_path):
    """MuJoCo gets the same parts: a post on the cup's floor stands (a solid cylinder
    would have thrown it out), one hanging inside it over nothing falls onto the floor,
    and spheres and meshes simulate too (they used to stop the model's build)."""
    pytest.importorskip("mujoco")
    from hybrid.physics import build_mjcf, simulate

    sc = load_scene(scene_of(tmp_path, CUP + "  k: {shape: cylinder, size: [0.025, 0.16], "
                                             "position: [0.12, 0.01, 0.688]}\n"))
    assert build_mjcf(sc, {}).count('<mesh name="cup/part') == CUP_SEGMENTS
    rep = simulate(sc, {}, duration=0.5)
    assert rep.stands, rep.reasons()
    rep = simulate(sc, {"k": [0.12, 0.01, 0.72, 1, 0, 0, 0]}, duration=0.5)
    assert rep.objects["k"].final_drift_m == pytest.approx(0.032, abs=3e-3)
    bins = load_scene(ROOT / "tests/data/bins/bins-3.yaml")
    assert simulate(bins, {}, duration=0.3).stands
