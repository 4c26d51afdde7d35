"""Object shapes beyond box and cylinder: sphere, bin (an open box), mesh.

Each kind is collided as its convex parts (fcl signed distances against analytic
values), a bin's floor is a support surface and its walls are collided, mesh files
are read relative to the scene and refused with one message when unusable, and a
small problem with each kind plans to a path the validator accepts.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import fcl
import numpy as np
import pytest

from hybrid.errors import SceneError
from hybrid.validation import check_configuration
from hybrid.world import load_scene
from hybrid.world.collision import pair_distance, scene_penetrations, shape_geometry

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests/data"
MESHES = DATA / "meshes"

TABLE = "  table: {shape: box, size: [1.0, 1.0, 0.04], position: [0.0, 0.0, 0.58], fixed: true}\n"


def scene_of(tmp_path: Path, body: str, mesh_dir: Path | None = None) -> Path:
    d = tmp_path / "scene"
    d.mkdir(exist_ok=True)
    if mesh_dir is not None:
        for f in mesh_dir.iterdir():
            (d / f.name).write_bytes(f.read_bytes())
    p = d / "scene.yaml"
    p.write_text("robot: default\nobjects:\n" + TABLE + body)
    return p


def _objects(o):
    """fcl objects of an ObjectSpec's parts at its scene pose."""
    R, p = o.rotation, np.asarray(o.position, float)
    return [fcl.CollisionObject(shape_geometry(sh), fcl.Transform(R @ sh.origin.R, p + R @ sh.origin.t))
            for sh in o.parts()]


def _distance(o, other) -> float:
    return min(pair_distance(a, b)[0] for a in _objects(o) for b in _objects(other))


def _sphere_at(c, r):
    return fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(np.eye(3), np.asarray(c, float)))


# ----------------------------------------------------------------------------- sphere


@pytest.mark.parametrize("gap", [0.05, 0.01, -0.0015])
def test_sphere_signed_distance_is_analytic(tmp_path, gap):
    r1, r2 = 0.03, 0.05
    x2 = r1 + r2 + gap
    sc = load_scene(scene_of(tmp_path, f"  a: {{shape: sphere, size: [{r1}], position: [0, 0, 0.8], fixed: true}}\n"
                                       f"  b: {{shape: sphere, size: [{r2}], position: [{x2}, 0, 0.8], "
                                       "fixed: true}\n"))
    a, b = sc.objects["a"], sc.objects["b"]
    assert _distance(a, b) == pytest.approx(gap, abs=2e-5)
    # a sphere above a box face: centre height - radius - the face's height (fcl's GJK
    # for sphere x box is accurate to ~3e-5 m, sphere x sphere is closed-form)
    assert _distance(a, sc.objects["table"]) == pytest.approx(0.8 - r1 - 0.6, abs=1e-4)


def test_sphere_rests_and_nothing_rests_on_it(tmp_path):
    sc = load_scene(scene_of(tmp_path, "  a: {shape: sphere, size: [0.03], position: [0, 0, 0.63]}\n"))
    a = sc.objects["a"]
    assert (a.height, a.bottom_z, sc.supporter_of("a")) == (pytest.approx(0.06), pytest.approx(0.6), "table")
    with pytest.raises(SceneError, match="floats"):
        load_scene(scene_of(tmp_path, "  a: {shape: sphere, size: [0.03], position: [0, 0, 0.63]}\n"
                                      "  c: {shape: box, size: [0.02, 0.02, 0.02], position: [0, 0, 0.67]}\n"))
    assert _distance(a, sc.objects["table"]) == pytest.approx(0.0, abs=1e-4)
    reasons, _ = check_configuration(sc, {})
    assert reasons == []


# ----------------------------------------------------------------------------- bin

BIN = "  bin: {shape: bin, size: [0.3, 0.2, 0.1], wall: 0.01, position: [0.1, 0.0, 0.65], fixed: true}\n"


def test_bin_is_a_floor_and_four_walls(tmp_path):
    sc = load_scene(scene_of(tmp_path, BIN))
    b = sc.objects["bin"]
    parts = b.parts()
    assert len(parts) == 5
    assert b.top_z == pytest.approx(0.61)  # the floor's top, not the rim (0.7)
    assert b.half_xy == pytest.approx((0.14, 0.09))
    # a sphere in the middle just above the floor is clear of every part by 1 mm
    probe = _sphere_at([0.1, 0.0, 0.61 + 0.021], 0.02)
    d = min(pair_distance(o, probe)[0] for o in _objects(b))
    assert d == pytest.approx(0.001, abs=1e-6)
    # and one at the inner face of the +x wall (x = 0.1 + 0.15 - 0.01) touches it
    probe = _sphere_at([0.24 - 0.02, 0.0, 0.66], 0.02)
    assert min(pair_distance(o, probe)[0] for o in _objects(b)) == pytest.approx(0.0, abs=1e-6)


def test_box_inside_bin_validates_through_wall_does_not(tmp_path):
    inside = "  k: {shape: box, size: [0.06, 0.06, 0.06], position: [0.2, 0.0, 0.64]}\n"
    sc = load_scene(scene_of(tmp_path, BIN + inside))
    assert sc.supporter_of("k") == "bin"
    reasons, info = check_configuration(sc, {})
    assert reasons == [] and info["supports"]["k"] == ["bin"]
    # moved 4 cm to +x: its side (0.27) is past the wall's inner face (0.24)
    reasons, _ = check_configuration(sc, {"k": np.r_[0.24, 0.0, 0.64, 1, 0, 0, 0]})
    assert any("bin and k interpenetrate" in r for r in reasons), reasons
    # standing on the rim is not standing on the floor
    reasons, _ = check_configuration(sc, {"k": np.r_[0.1, 0.0, 0.73, 1, 0, 0, 0]})
    assert any("k floats" in r for r in reasons), reasons
    # a scene that starts with the box through the wall is refused at load
    through = "  k: {shape: box, size: [0.06, 0.06, 0.06], position: [0.25, 0.0, 0.64]}\n"
    with pytest.raises(SceneError, match="interpenetrates"):
        load_scene(scene_of(tmp_path, BIN + through))
    assert scene_penetrations(sc) == []


def test_bin_wall_checked(tmp_path):
    with pytest.raises(SceneError) as e:
        load_scene(scene_of(tmp_path, BIN.replace("wall: 0.01", "wall: 0.2")))
    assert e.value.field == "objects.bin.wall"


# ----------------------------------------------------------------------------- mesh


@pytest.mark.parametrize("file, height", [("block.stl", 0.05), ("ball.obj", None), ("can.glb", 0.06)])
def test_mesh_files_load_relative_to_the_scene(tmp_path, file, height):
    p = scene_of(tmp_path, f"  m: {{shape: mesh, file: {file}, position: [0, 0, 0.7], fixed: true}}\n", MESHES)
    m = load_scene(p).objects["m"]
    assert len(m.parts()) == 1 and m.parts()[0].shape == "convex"
    if height is not None:
        assert m.height == pytest.approx(height, abs=1e-6)  # (glb stores float32)
    assert np.allclose(m.hull_vertices.max(0), -m.hull_vertices.min(0))  # centred at its bounding box


def test_mesh_hull_distance_is_the_box_distance(tmp_path):
    """block.stl is a 6 x 4 x 5 cm box: its hull's signed distance to a sphere is the
    box's, beside a face and past a corner."""
    p = scene_of(tmp_path, "  m: {shape: mesh, file: block.stl, position: [0, 0, 0.625], yaw: 0.3}\n", MESHES)
    sc = load_scene(p)
    m = sc.objects["m"]
    assert sc.supporter_of("m") == "table"
    R = m.rotation
    for local, want in (([0.03 + 0.05, 0, 0], 0.04), ([0.03 + 0.03, 0.02 + 0.04, 0.025 + 0.0], 0.04)):
        c = m.position + R @ np.array(local)
        d = min(pair_distance(o, _sphere_at(c, 0.01))[0] for o in _objects(m))
        assert d == pytest.approx(want, abs=1e-4)  # (fcl GJK: ~4e-5 m)


def test_mesh_decomposition_keeps_the_concave_corner_free(tmp_path):
    pytest.importorskip("vhacdx")
    body = "  m: {shape: mesh, file: ell.obj, collision: COLL, position: [0, 0, 0.7], fixed: true}\n"
    hull = load_scene(scene_of(tmp_path, body.replace("COLL", "hull"), MESHES)).objects["m"]
    dec = load_scene(scene_of(tmp_path, body.replace("COLL", "decomposition"), MESHES)).objects["m"]
    assert len(hull.parts()) == 1 and len(dec.parts()) >= 2
    # ell.obj: a bar x in [-4, 4] cm, z in [-1.5, 1.5] and a post x in [-4, -1], z in [1.6, 7.6];
    # its bounding box centre is at z = 3.05 cm. A 5 mm ball in the corner between them
    c = np.array([0.01, 0.0, 0.03 - 0.0305]) + hull.position
    probe = _sphere_at(c, 0.005)
    assert min(pair_distance(o, probe)[0] for o in _objects(hull)) < 0  # inside the hull
    assert min(pair_distance(o, probe)[0] for o in _objects(dec)) > 0.004  # clear of the pieces


@pytest.mark.parametrize("file, extra, words", [
    ("missing.stl", "", "mesh file not found"),
    ("garbage.obj", "", "cannot read the mesh file"),
    ("flat.stl", "", "points lie in a plane"),
    ("open.stl", ", collision: decomposition", "closed (watertight)"),
    ("scene.yaml", "", "expected a mesh file"),
])
def test_bad_mesh_file_one_message(tmp_path, file, extra, words):
    p = scene_of(tmp_path, f"  m: {{shape: mesh, file: {file}, position: [0, 0, 0.7], fixed: true{extra}}}\n",
                 MESHES)
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert e.value.field == "objects.m.file" and e.value.line == 4 and e.value.file == p, str(e.value)
    assert words in str(e.value)


def test_bad_mesh_file_cli_exit_2(tmp_path):
    p = scene_of(tmp_path, "  m: {shape: mesh, file: missing.stl, position: [0, 0, 0.7], fixed: true}\n")
    r = subprocess.run([sys.executable, "-m", "hybrid", "plan", str(DATA / "bins/domain.pddl"),
                        str(DATA / "bins/bins-3.pddl"), "--scene", str(p)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "objects.m.file" in r.stderr and "mesh file not found" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("body, field", [
    ("  m: {shape: mesh, position: [0, 0, 0.7], fixed: true}\n", "objects.m.file"),
    ("  m: {shape: mesh, file: block.stl, size: [1, 1, 1], position: [0, 0, 0.7], fixed: true}\n", "objects.m.size"),
    ("  m: {shape: box, file: block.stl, size: [1, 1, 1], position: [0, 0, 0.7], fixed: true}\n", "objects.m.file"),
    ("  m: {shape: sphere, size: [0.1, 0.2], position: [0, 0, 0.7], fixed: true}\n", "objects.m.size"),
])
def test_bad_shape_fields(tmp_path, body, field):
    with pytest.raises(SceneError) as e:
        load_scene(scene_of(tmp_path, body, MESHES))
    assert e.value.field == field, str(e.value)


# ----------------------------------------------------------------------------- drawing


def test_png_drawing_has_every_kind(tmp_path):
    from hybrid.viz.render import _faces, drawing

    sc = load_scene(DATA / "bins/bins-3.yaml")
    d = drawing(sc, {})
    m = sc.objects["m1"]
    tri = sum(1 for f in d.faces if len(f) == 3)
    assert tri >= len(m.mesh[1]) + 80  # the mesh's triangles and the ball's icosphere
    quads = sum(1 for f in d.faces if len(f) == 4)
    assert quads >= 2 * 5 * 6  # each bin: floor and four walls, six faces each
    # a robot's convex link is drawn as its hull, not as a cylinder
    hull = m.parts()[0]
    f = _faces("convex", hull.size, np.eye(3), np.zeros(3), hull.vertices, hull.faces)
    assert len(f) == len(hull.faces) and np.allclose(np.concatenate(f).max(0), hull.vertices.max(0))


def test_rerun_logs_every_kind(tmp_path):
    rr = pytest.importorskip("rerun")
    from hybrid.viz.rerun_log import RerunLogger

    sc = load_scene(DATA / "bins/bins-3.yaml")
    log = RerunLogger(tmp_path / "x.rrd")
    log.log_scene(sc)
    assert log._ok
    del rr


# ----------------------------------------------------------------------------- end to end


def test_box_sphere_and_mesh_into_bins_plan_to_a_validated_path():
    import hybrid
    from hybrid.validation import validate

    dom, prob, scene = DATA / "bins/domain.pddl", DATA / "bins/bins-3.pddl", DATA / "bins/bins-3.yaml"
    sol = hybrid.plan(hybrid.load(dom, prob, scene=scene), seed=0)
    rep = sol.to_json()
    assert sol.feasible and rep["levels"]["path"]["feasible"]
    res = validate(dom, prob, rep, scene=scene)
    assert res.valid, res.reasons
    assert res.checks["final"]["supports"] == {"b1": ["redbin"], "ball": ["greenbin"], "m1": ["greenbin"]}
    assert "path" in res.checks
