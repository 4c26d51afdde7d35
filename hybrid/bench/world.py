"""`hybrid bench world`: forward kinematics + Jacobians, and signed distances.

Rows (median of ``--repeat`` runs, after one warm-up):

- ``fk+jac``: FK with position and angular Jacobians for T configurations of
  the default robot with its 6-DoF manipulation frame and the 25 objects of
  ``geometry/tower-25-s0.yaml`` (target 20 ms for T = 1000);
- ``fk``: the same without Jacobians;
- ``fk+jac planar``: the level-1 kinematics, every piece on a planar joint on
  its table (n = 13 + 3 * 25), T = 100;
- ``distances broadphase``: signed distances with witness points for every
  relevant pair (filters + margin) among 50 moving objects and the robot in one
  configuration, found by fcl's dynamic AABB tree (target 2 ms);
- ``distances all pairs``: the same pairs found by a plain loop over every
  allowed pair, to show what the broadphase saves;
- ``distance gradient``: the (P, n) Jacobian of those distances.

With ``--robot NAME`` (a robot file or entry, e.g. ``panda`` from the robots extra)
the FK rows time that robot alone (with the manipulation frame; every frame's
Jacobian, T configurations around its home) and the distance rows put it among
the 50 objects instead of the default robot; the targets are the same, except the
distances' (3 ms: issue 17's figure for a URDF arm, whose links are mesh hulls of
~140 vertices rather than boxes).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

DESCRIPTION = "world model: batched FK + Jacobians, fcl signed distances"
COLUMNS = ["name", "time_s", "target_s", "meets", "size"]
REPO = Path(__file__).resolve().parents[2]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--T", type=int, default=1000, help="configurations per FK batch (default 1000)")
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per row (median)")
    parser.add_argument("--margin", type=float, default=0.05, help="distance margin in m (default 0.05)")
    parser.add_argument("--objects", type=int, default=50, help="objects for the distance rows (default 50)")
    parser.add_argument("--robot", default="default",
                        help="robot of geometry/robots (e.g. panda, with the robots extra); default: default")


def _time(fn: Callable[[], Any], repeat: int) -> float:
    fn()
    ts = []
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def _row(name: str, t: float, target: float | None, size: str) -> dict:
    return {"name": name, "time_s": t, "target_s": target, "meets": None if target is None else t <= target, "size": size}


def distance_world(n_objects: int, seed: int = 0, robot_name: str = "default"):
    """The default robot plus n tower pieces (cylinders 0.05 x 0.2, boards) on free
    joints, scattered over the two tables' region at random orientations."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from hybrid.world import load_robot
    from hybrid.world.kinematics import Frame, World
    from hybrid.world.scene import ShapeSpec

    rng = np.random.default_rng(seed)
    robot = World.from_robot(load_robot(robot_name))
    frames, q = list(robot.frames), [robot.home()]
    for k in range(n_objects):
        if rng.random() < 0.6:
            sh = ShapeSpec("cylinder", (0.05, 0.2))
        else:
            sh = ShapeSpec("box", (0.1 + 0.3 * rng.random(), 0.1 + 0.6 * rng.random(), 0.02))
        frames.append(Frame(f"o{k}", None, "free", limits=np.array([[-5.0, 5.0]] * 6), home=np.zeros(6),
                            shapes=(sh,), kind="object"))
        pos = rng.uniform([-1.8, -1.2, 0.6], [1.0, 1.2, 1.4])
        q.append(np.r_[pos, Rotation.random(random_state=int(rng.integers(1 << 30))).as_rotvec()])
    return World(tuple(frames)), np.concatenate(q)


def run(args: argparse.Namespace) -> list[dict]:
    import numpy as np

    from hybrid.world import load_scene
    from hybrid.world.kinematics import World

    rows = []
    if args.robot != "default":
        return _robot_rows(args)
    scene = load_scene(REPO / "geometry" / "tower-25-s0.yaml")
    world = World.from_scene(scene)
    rng = np.random.default_rng(0)
    Q = world.home() + rng.uniform(-0.5, 0.5, size=(args.T, world.n))
    size = f"T={args.T} F={len(world.frames)} n={world.n}"

    def fk_all():
        fk = world.fk(Q)
        return fk.Jpos, fk.Jang  # the full (T, F, 3, n) arrays

    rows.append(_row("fk+jac (T,F,3,n) arrays", _time(fk_all, args.repeat), 0.020 if args.T == 1000 else None, size))
    rows.append(_row("fk+jac moving frames", _time(lambda: world.fk(Q), args.repeat),
                     0.020 if args.T == 1000 else None, size))
    rows.append(_row("fk", _time(lambda: world.fk(Q, jacobians=False), args.repeat), None, size))

    wp, qp = world, world.home()
    for name, o in scene.objects.items():
        if not o.fixed:
            wp, qp = wp.reparent(name, scene.supporter_of(name), qp, "planar")
    Qp = qp + rng.uniform(-0.05, 0.05, size=(100, wp.n))
    rows.append(_row("fk+jac planar", _time(lambda: wp.fk(Qp), args.repeat), None,
                     f"T=100 F={len(wp.frames)} n={wp.n}"))

    rows += _distance_rows(args)
    return rows


def _robot_rows(args: argparse.Namespace) -> list[dict]:
    import numpy as np

    from hybrid.world import load_robot
    from hybrid.world.kinematics import World

    world = World.from_robot(load_robot(args.robot))
    rng = np.random.default_rng(0)
    Q = np.clip(world.home() + rng.uniform(-0.5, 0.5, size=(args.T, world.n)), world.lower, world.upper)
    size = f"robot={args.robot} T={args.T} F={len(world.frames)} n={world.n}"

    def fk_all():
        fk = world.fk(Q)
        return fk.Jpos, fk.Jang

    target = 0.020 if args.T == 1000 else None
    rows = [_row("fk+jac (T,F,3,n) arrays", _time(fk_all, args.repeat), target, size),
            _row("fk+jac moving frames", _time(lambda: world.fk(Q), args.repeat), target, size),
            _row("fk", _time(lambda: world.fk(Q, jacobians=False), args.repeat), None, size)]
    return rows + _distance_rows(args)


def _distance_rows(args: argparse.Namespace) -> list[dict]:
    from hybrid.world.collision import CollisionModel, pair_distance

    rows = []
    dw, dq = distance_world(args.objects, robot_name=args.robot)
    model = CollisionModel(dw)
    fk1 = dw.fk(dq)
    res = model.signed_distances(fk1, margin=args.margin)
    allowed = model.allowed_pairs()
    dsize = f"objects={args.objects} shapes={len(model.specs)} allowed={len(allowed)} within={len(res)}"
    rows.append(_row("distances broadphase", _time(lambda: model.signed_distances(fk1, margin=args.margin), args.repeat),
                     0.002 if args.robot == "default" else 0.003, dsize))

    def brute():
        model.update(fk1)
        out = []
        for i, j in allowed:
            d = pair_distance(model.objects[i], model.objects[j])[0]
            if d < args.margin:
                out.append(d)
        return out

    n_brute = len(brute())
    if n_brute != len(res):  # the broadphase must not miss pairs
        raise RuntimeError(f"broadphase found {len(res)} pairs, the full loop {n_brute}")
    rows.append(_row("distances all pairs", _time(brute, max(1, args.repeat // 3)), None, dsize))
    rows.append(_row("distance gradient", _time(lambda: model.distance_jacobian(fk1, res), args.repeat), None,
                     f"P={len(res)} n={dw.n}"))
    return rows
