"""Signed distance, witness-point gradients, broadphase completeness, filters."""

from __future__ import annotations

from pathlib import Path

import fcl
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hybrid.world import load_scene
from hybrid.world.collision import (
    CollisionModel,
    fcl_convex,
    fcl_geometry,
    pair_distance,
    signed_distances,
)
from hybrid.world.kinematics import MANIP, Frame, World
from hybrid.world.rotations import rot_z
from hybrid.world.scene import Origin, ShapeSpec

REPO = Path(__file__).resolve().parents[2]


def free_objects_world(rng, n: int, spread: float = 0.5) -> tuple[World, np.ndarray]:
    """n random boxes/cylinders, each on a free joint, plus a 2-link arm with shapes."""
    frames = [
        Frame("j1", None, "revolute", axis=np.array([0, 0, 1.0]), limits=np.array([[-3, 3]]), home=np.zeros(1),
              shapes=(ShapeSpec("box", (0.5, 0.1, 0.1), Origin(np.eye(3), np.array([0.25, 0, 0]))),)),
        Frame("j2", "j1", "revolute", axis=np.array([0, 1.0, 0]), origin_t=np.array([0.5, 0, 0]),
              limits=np.array([[-3, 3]]), home=np.zeros(1),
              shapes=(ShapeSpec("cylinder", (0.05, 0.4), Origin(Rotation.from_euler("y", 90, degrees=True).as_matrix(),
                                                                np.array([0.2, 0, 0]))),)),
    ]
    q = [rng.uniform(-1, 1, 2)]
    for k in range(n):
        shape = ("box", "cylinder")[k % 2]
        size = tuple(rng.uniform(0.05, 0.3, 3)) if shape == "box" else (rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.3))
        frames.append(Frame(f"o{k}", None, "free", limits=np.array([[-5, 5]] * 6), home=np.zeros(6),
                            shapes=(ShapeSpec(shape, size),), kind="object"))
        q.append(np.r_[rng.uniform(-spread, spread, 3), Rotation.random(random_state=int(rng.integers(1 << 30))).as_rotvec()])
    return World(tuple(frames)), np.concatenate(q)


def test_broadphase_finds_every_pair_within_margin():
    rng = np.random.default_rng(0)
    w, q = free_objects_world(rng, 30, spread=0.8)
    model = CollisionModel(w)
    fk = w.fk(q)
    margin = 0.15
    res = model.signed_distances(fk, margin=margin)
    brute = set()
    for i, j in model.allowed_pairs():
        d, _, _ = pair_distance(model.objects[i], model.objects[j])
        if d < margin:
            brute.add((int(i), int(j)))
    got = {tuple(map(int, s)) for s in res.shapes}
    assert got == brute and len(got) > 10
    assert (res.d < margin).all() and (res.d < 0).any()  # some penetrating pairs too
    # the witness points realise the distance
    np.testing.assert_allclose(np.linalg.norm(res.p2 - res.p1, axis=1), np.abs(res.d), atol=1e-6)


@pytest.mark.parametrize("seed", [1, 2])
def test_distance_gradient_matches_fd(seed):
    """d' = n . (J_p2 - J_p1) with n = (p2 - p1)/d, for separated and penetrating
    pairs. Polytope pairs (boxes: the robot links, blocks, boards) are exact; fcl's
    GJK/EPA stops at a tolerance on curved shapes, so pairs with a cylinder get a
    normal that is off by ~1e-3 (measured) and are held to a looser bound."""
    rng = np.random.default_rng(seed)
    w, q = free_objects_world(rng, 12, spread=0.35)
    model = CollisionModel(w)
    fk = w.fk(q)
    res = model.signed_distances(fk, margin=0.3)
    assert len(res) > 10 and (res.d < 0).sum() >= 2 and (res.d > 0).sum() >= 2
    J = model.distance_jacobian(fk, res)
    np.testing.assert_allclose(np.linalg.norm(res.normal, axis=1), 1.0, atol=1e-9)

    def fd(h):
        num = np.zeros_like(J)
        for j in range(w.n):
            e = np.zeros(w.n)
            e[j] = h
            dp = model.signed_distances(w.fk(q + e, jacobians=False), pairs=res.pairs).d
            dm = model.signed_distances(w.fk(q - e, jacobians=False), pairs=res.pairs).d
            num[:, j] = (dp - dm) / (2 * h)
        return num

    boxes = np.array([all(model.specs[k].shape == "box" for k in sh) for sh in res.shapes])
    assert boxes.sum() >= 5 and (~boxes).sum() >= 5
    err_fine = np.abs(J - fd(1e-6)).max(axis=1)
    assert err_fine[boxes].max() < 1e-6
    assert (res.d[boxes] < 0).any()  # penetrating polytope pairs are exact too
    err = np.abs(J - fd(1e-4)).max(axis=1)  # curved: h above the GJK noise
    assert np.median(err[~boxes]) < 2e-3 and np.quantile(err[~boxes], 0.9) < 2e-2


def test_signed_distance_of_primitives_is_exact():
    def obj(g, p, yaw=0.0):
        return fcl.CollisionObject(g, fcl.Transform(rot_z(yaw), np.array(p, float)))
    a = obj(fcl_geometry("box", (1.0, 1.0, 1.0)), [0, 0, 0])
    for gap in (0.3, 0.01, -0.01, -0.2):
        b = obj(fcl_geometry("cylinder", (0.2, 0.4)), [0.5 + 0.2 + gap, 0.1, 0.0])
        d, p1, p2 = pair_distance(a, b)
        assert d == pytest.approx(gap, abs=1e-6)
    # convex hull of a box mesh behaves like the primitive
    import trimesh
    mesh = trimesh.creation.box(extents=(0.3, 0.2, 0.1))
    c = fcl.CollisionObject(fcl_convex(mesh), fcl.Transform(np.eye(3), np.array([0.5 + 0.15 + 0.05, 0, 0])))
    assert pair_distance(a, c)[0] == pytest.approx(0.05, abs=1e-6)
    c2 = fcl.CollisionObject(fcl_convex(mesh), fcl.Transform(np.eye(3), np.array([0.5 + 0.15 - 0.04, 0, 0])))
    assert pair_distance(a, c2)[0] == pytest.approx(-0.04, abs=1e-6)


def test_exact_contact_is_zero_not_garbage():
    """fcl's EPA gives ~-1.4 m for some exactly touching box pairs; we fix that."""
    rng = np.random.default_rng(0)
    table = fcl.CollisionObject(fcl.Box(1.7, 2.5, 0.04), fcl.Transform(np.eye(3), np.array([-1.15, 0, 0.58])))
    for _ in range(200):
        g = fcl.Box(0.3738, 0.464, 0.02)
        b = fcl.CollisionObject(g, fcl.Transform(rot_z(rng.uniform(-3, 3)), np.array([rng.uniform(-1.8, -0.5), rng.uniform(-1, 1), 0.61])))
        for o1, o2 in ((b, table), (table, b)):
            assert abs(pair_distance(o1, o2)[0]) < 1e-9


@pytest.fixture(scope="module")
def tower():
    scene = load_scene(REPO / "geometry" / "tower-6-s0.yaml")
    return scene, World.from_scene(scene)


def test_filters_supporter_held_adjacent_static(tower):
    scene, w = tower
    q = w.home()
    # grasp b1: it hangs from the manipulation frame, overlapping the hand on purpose
    w2, q2 = w.reparent("b1", MANIP, q, "fixed")
    model = CollisionModel(w2, held="b1")
    allowed = {tuple(sorted((model.names[i], model.names[j]))) for i, j in model.allowed_pairs()}
    assert ("elbow", "shoulder") not in allowed and ("lift", "shoulder") not in allowed  # adjacent links
    assert ("b1", "wrist") not in allowed  # held object vs gripper body
    assert ("c1", "side") not in allowed  # both static: constant distance
    assert ("b1", "side") in allowed and ("elbow", "lift") in allowed
    # a placed object touching its supporter: contact, not collision
    w3, q3 = w.reparent("c1", "target", q, "planar")
    q3[w3.joint_slices["c1"]] = [0.0, 0.0, 0.3]
    m3 = CollisionModel(w3)
    res = m3.signed_distances(w3.fk(q3), margin=0.05)
    assert ("target", "c1") not in res.pairs and ("c1", "target") not in res.pairs
    direct = m3.signed_distances(w3.fk(q3), pairs=[("c1", "target")])
    assert abs(direct.d[0]) < 1e-9  # it does touch
    # a board on two posts: the second supporter is filtered by `supports`
    m4 = CollisionModel(w3, supports={"b1": ("c1", "c2")})
    allowed4 = {tuple(sorted((m4.names[i], m4.names[j]))) for i, j in m4.allowed_pairs()}
    assert ("b1", "c1") not in allowed4


def test_one_call_signed_distances_and_gradient(tower):
    scene, w = tower
    q = w.home()
    q[w.joint_slices["base"]] = [-0.5, 0.0, 0.0]  # drive toward the side table
    q[w.joint_slices["lift"]] = [0.75]
    pairs, d, p1, p2, J = signed_distances(w, q, margin=0.3, jacobian=True)
    assert len(pairs) == len(d) == len(J) > 0 and J.shape[1] == w.n
    k = int(np.argmin(d))
    e = np.zeros(w.n)
    e[w.joint_slices["lift"]] = 1e-5
    dp = signed_distances(w, q + e, pairs=[pairs[k]])[1]
    dm = signed_distances(w, q - e, pairs=[pairs[k]])[1]
    assert J[k, w.joint_slices["lift"]][0] == pytest.approx(((dp - dm) / 2e-5)[0], abs=1e-4)


def test_scene_penetrations(tower):
    from hybrid.world.collision import scene_penetrations
    scene, _ = tower
    assert scene_penetrations(scene) == []  # resting on the table is contact


@pytest.mark.parametrize("name", ["tower-3", "tower-6-s0", "tower-12-s0", "tower-25-s0"])
def test_home_is_collision_free_in_committed_scenes(name):
    scene = load_scene(REPO / "geometry" / f"{name}.yaml")
    w = World.from_scene(scene)
    model = CollisionModel(w)
    res = model.signed_distances(w.fk(w.home()), margin=10.0)
    assert len(res) > 0 and res.d.min() > 0.05


def test_bench_world_runs_small(tmp_path, capsys):
    import json

    from hybrid.cli import main

    out = tmp_path / "w.json"
    assert main(["bench", "world", "--T", "20", "--repeat", "1", "--objects", "12", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    names = [r["name"] for r in rows]
    assert "distances broadphase" in names and "fk+jac moving frames" in names
    assert all(r["time_s"] > 0 for r in rows)
