"""trimesh shapes match the collision primitives; configurations export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from hybrid.world import load_scene
from hybrid.world.kinematics import MANIP, World
from hybrid.world.meshes import configuration_scene, export_configuration, shape_mesh, to_trimesh

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def scene():
    return load_scene(REPO / "geometry" / "tower-6-s0.yaml")


def test_every_object_mesh_matches_its_geometry(scene):
    for o in scene.objects.values():
        m = to_trimesh(o)
        lo, hi = m.bounds
        assert hi[2] == pytest.approx(o.top_z, abs=1e-9) and lo[2] == pytest.approx(o.bottom_z, abs=1e-9)
        np.testing.assert_allclose(m.vertices.mean(axis=0)[:2], o.position[:2], atol=1e-6)
        assert m.is_watertight
        if o.shape == "box":
            assert m.volume == pytest.approx(np.prod(o.size), rel=1e-9)
            # in the object's frame the mesh spans exactly the full sizes
            local = (m.vertices - o.position) @ o.rotation
            np.testing.assert_allclose(local.max(axis=0) - local.min(axis=0), o.size, atol=1e-9)
        else:
            r, h = o.size
            assert m.volume == pytest.approx(np.pi * r * r * h, rel=0.01)  # 32-gon
        assert (m.visual.face_colors[0, :3] == np.round(np.array(o.color[:3]) * 255)).all()


def test_cup_is_open_container():
    cup = shape_mesh("cup", (0.05, 0.1))
    closed = shape_mesh("cylinder", (0.05, 0.1))
    np.testing.assert_allclose(cup.bounds, closed.bounds, atol=1e-12)
    assert cup.volume < 0.5 * closed.volume  # hollow
    # no lid: at the rim every vertex is on the wall; the floor is at the bottom
    v = cup.vertices
    rho = np.hypot(v[:, 0], v[:, 1])
    assert (rho[v[:, 2] > 0.05 - 1e-9] > 0.05 - 0.0081).all()
    inner = rho < 0.05 - 0.0081
    assert inner.any() and v[inner, 2].max() < -0.05 + 0.0081 + 1e-9


def test_configuration_follows_the_robot_and_exports(scene, tmp_path):
    w = World.from_scene(scene)
    q = w.home()
    s0 = configuration_scene(w, q)
    assert set(s0.geometry) == {n for n in w.names if w.frame(n).shapes}
    q2 = q.copy()
    q2[w.joint_slices["base"]] = [0.5, 0.5, 0.0]
    s1 = configuration_scene(w, q2)
    np.testing.assert_allclose(s1.geometry["wrist"].bounds - s0.geometry["wrist"].bounds, [[0.6, 0.5, 0]] * 2, atol=1e-9)
    np.testing.assert_allclose(s1.geometry["c1"].bounds, s0.geometry["c1"].bounds)  # objects stay
    # a grasped object follows the hand
    w2, qg = w.reparent("c1", MANIP, q, "fixed")
    qg2 = qg.copy()
    qg2[w2.joint_slices["lift"]] += 0.3
    sg = configuration_scene(w2, qg2)
    assert sg.geometry["c1"].bounds[1, 2] == pytest.approx(scene.objects["c1"].top_z + 0.3)
    for ext in ("glb", "obj", "stl"):
        p = export_configuration(w, q, tmp_path / f"conf.{ext}")
        back = trimesh.load(p, force="mesh")
        np.testing.assert_allclose(back.bounds, s0.bounds, atol=1e-5)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["conf.glb", "conf.obj", "conf.stl"]


def test_export_bad_path(scene, tmp_path):
    from hybrid.errors import InputError

    w = World.from_scene(scene)
    with pytest.raises(InputError):
        export_configuration(w, w.home(), tmp_path / "conf.xyz")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError):
        export_configuration(w, w.home(), tmp_path / "afile" / "conf.glb")  # parent is a file
    with pytest.raises(InputError):
        export_configuration(w, w.home(), tmp_path)  # a directory
