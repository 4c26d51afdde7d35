"""Scenes and generators of the single-table domains (blocksworld, cup).

Every committed blocksworld/cup problem has a scene that loads and matches its
``:init``; the generators are deterministic and their instances load; the cup
objective raises the cup and the blocksworld goal is reached, both validated
by ``hybrid validate``.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.cli import main
from hybrid.symbolic import load_task
from hybrid.world import load_scene
from hybrid.world.generators import (
    BUILD_AREA,
    MAX_BLOCKS,
    MAX_CUP_OBJECTS,
    TABLE_CENTER,
    TABLE_SIZE,
    TABLE_TOP,
    Item,
    _shelf_layout,
    generate_blocksworld,
    generate_cup,
    random_stacks,
    scene_for_task,
    scene_text,
)
from hybrid.world.scene import rests_on
from hybrid.world.tower import _corners, _separated, draw_pieces

REPO = Path(__file__).resolve().parents[2]
BW = REPO / "pddl" / "blocksworld"
CUP = REPO / "pddl" / "cup"
GEOM = REPO / "geometry"

COMMITTED = sorted(
    [(BW / "domain.pddl", p) for p in BW.glob("blocks-*.pddl")]
    + [(CUP / "domain.pddl", p) for p in CUP.glob("cup-*.pddl")],
    key=lambda dp: dp[1].name,
)
IDS = [p.stem for _, p in COMMITTED]


@cache
def _task(domain: Path, problem: Path):
    return load_task(domain, problem)


def _pose(row: list[float]) -> tuple[np.ndarray, float]:
    """Report pose [x, y, z, qw, qx, qy, qz] -> (position, yaw)."""
    w, x, y, z = row[3:7]
    return np.array(row[:3]), math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_every_committed_problem_has_a_scene():
    assert {p.stem for _, p in COMMITTED} >= {"blocks-3", "blocks-4", "blocks-6", "cup-3", "cup-6"}
    for _, p in COMMITTED:
        assert (GEOM / f"{p.stem}.yaml").is_file(), p.stem


@pytest.mark.parametrize("domain,problem", COMMITTED, ids=IDS)
def test_committed_scene_checks_and_loads(domain, problem, capsys):
    scene_path = GEOM / f"{problem.stem}.yaml"
    assert main(["check", str(domain), str(problem), "--scene", str(scene_path)]) == 0
    assert "OK" in capsys.readouterr().out
    prob = hybrid.load(domain, problem, scene=scene_path)
    scene = prob.scene
    assert set(scene.objects) == set(prob.task.objects)
    ks = prob.task.kinematics(prob.task.init)
    for x, ys in ks.supports.items():  # every initial (on x y) holds geometrically
        for y in ys:
            assert rests_on(scene.objects[x], scene.objects[y]), (x, y)
            assert scene.supporter_of(x) == y
    table = scene.objects["table"]
    assert table.fixed and abs(table.top_z - TABLE_TOP) < 1e-9
    assert all(scene.objects[o].bottom_z >= TABLE_TOP - 1e-9 for o in scene.movable)
    _assert_on_table_outside_build_area(scene)
    if "cup" in scene.objects:
        assert scene.objects["cup"].shape == "cup"


@pytest.mark.parametrize("domain,problem", COMMITTED, ids=IDS)
def test_committed_files_are_reproducible(domain, problem):
    """Hand-written problems: the scene is `hybrid generate scene` output (the command
    in its header). Generated instances (*-gen-N-sS): problem and scene are the
    generator's output for N and S."""
    scene_text_ = (GEOM / f"{problem.stem}.yaml").read_text()
    m = re.fullmatch(r"(blocks|cup)-gen-(\d+)-s(\d+)", problem.stem)
    if m:
        kind, n, seed = m.group(1), int(m.group(2)), int(m.group(3))
        inst = generate_blocksworld(n, seed) if kind == "blocks" else generate_cup(n, seed)
        assert inst.pddl == problem.read_text() and inst.scene == scene_text_
        return
    rel_d, rel_p = domain.relative_to(REPO), problem.relative_to(REPO)
    header = (f"scene of {problem.name} (hand-written problem)\n"
              f"made by: hybrid generate scene {rel_d} {rel_p} --seed 0")
    assert scene_for_task(_task(domain, problem), 0, header=header) == scene_text_


def test_random_stacks_are_states():
    names = [f"b{i}" for i in range(1, 8)]
    counts = set()
    for seed in range(200):
        stacks = random_stacks(np.random.default_rng(seed), names)
        assert sorted(b for s in stacks for b in s) == sorted(names)
        counts.add(len(stacks))
    assert min(counts) == 1 and max(counts) >= 5  # one tower up to many stacks


@pytest.mark.parametrize("n,seed", [(1, 0), (5, 0), (8, 3), (MAX_BLOCKS, 1)])
def test_generated_blocksworld_loads(tmp_path, n, seed):
    inst = generate_blocksworld(n, seed)
    (tmp_path / "p.pddl").write_text(inst.pddl)
    (tmp_path / "s.yaml").write_text(inst.scene)
    prob = hybrid.load(BW / "domain.pddl", tmp_path / "p.pddl", scene=tmp_path / "s.yaml")
    task = prob.task
    assert sorted(task.objects) == sorted(["table"] + [f"b{i}" for i in range(1, n + 1)])
    ks = task.kinematics(task.init)
    assert sum(len(s) for s in inst.stacks) == n
    for stack in inst.stacks:  # bottom on the table, each on the one below, geometrically
        names = [it.name for it in stack]
        assert ks.supports[names[0]] == ("table",)
        for below, above in itertools.pairwise(names):
            assert ks.supports[above] == (below,)
            assert prob.scene.supporter_of(above) == below
        assert task.holds(task.init, f"(clear {names[-1]})")
    assert sorted(b for s in inst.goal for b in s) == sorted(task.objects.keys() - {"table"})
    assert task.is_goal(task.init) == (n == 1)


def test_generated_blocksworld_goal_is_reachable(tmp_path):
    inst = generate_blocksworld(5, 2)
    (tmp_path / "p.pddl").write_text(inst.pddl)
    prob = hybrid.load(BW / "domain.pddl", tmp_path / "p.pddl")  # plain PDDL
    sol = hybrid.plan(prob, seed=0)
    task, state = prob.task, prob.task.init
    assert sol.plan
    for a in sol.plan:
        i = task.action_index(a)
        assert task.is_applicable(state, i)
        state = task.successor(state, i)
    assert task.is_goal(state)
    for stack in inst.goal:
        assert task.holds(state, f"(on {stack[0]} table)")
        for below, above in itertools.pairwise(stack):
            assert task.holds(state, f"(on {above} {below})")


@pytest.mark.parametrize("n,seed,blocks", [(1, 0, 0.25), (5, 0, 0.25), (10, 4, 0.0), (8, 1, 0.6)])
def test_generated_cup_loads(tmp_path, n, seed, blocks):
    inst = generate_cup(n, seed, blocks)
    (tmp_path / "p.pddl").write_text(inst.pddl)
    (tmp_path / "s.yaml").write_text(inst.scene)
    prob = hybrid.load(CUP / "domain.pddl", tmp_path / "p.pddl", scene=tmp_path / "s.yaml",
                       objective="cup-height")
    task, scene = prob.task, prob.scene
    assert len(scene.movable) == n + 1
    _assert_on_table_outside_build_area(scene)
    assert task.objects["cup"] == "container" and scene.objects["cup"].shape == "cup"
    for name in scene.movable:
        assert scene.supporter_of(name) == "table"
        assert task.holds(task.init, f"(on {name} table)")
    posts = [x for x, t in task.objects.items() if t in ("cylinder", "block")]
    lt = [(p, q) for p in posts for q in posts if p != q and task.holds(task.init, f"(lt {p} {q})")]
    assert len(lt) == len(posts) * (len(posts) - 1) // 2


def _assert_on_table_outside_build_area(scene) -> None:
    """Each footprint (oriented box; a round one as its square) lies on the table top
    and is disjoint from the build area kept free at the table centre."""
    c = np.array(TABLE_CENTER)
    area = _corners(*c, 0.0, BUILD_AREA[0] / 2, BUILD_AREA[1] / 2)
    for o in scene.objects.values():
        if o.fixed:
            continue
        quad = _corners(o.position[0], o.position[1], o.yaw, *o.half_xy)
        assert (np.abs(quad - c) <= np.array(TABLE_SIZE) / 2 + 1e-9).all(), o.name
        assert _separated(quad, area, 0.0), o.name


@pytest.mark.parametrize("n,seed", [(30, 0), (40, 3)])
def test_shelf_fallback_layout_is_valid(tmp_path, n, seed):
    """The deterministic fallback (used when random placement finds no spot) packs
    many pieces without overlap (load_scene checks interpenetration), on the table,
    around the build area."""
    pieces = [Item(p.name, p.kind, p.size) for p in draw_pieces(np.random.default_rng(seed), n, 0.25)]
    stacks = [[p] for p in pieces] + [[Item("cup", "cup", (0.04, 0.1))]]
    poses = _shelf_layout(stacks)
    assert poses is not None
    (tmp_path / "s.yaml").write_text(scene_text(stacks, poses, "shelf test"))
    scene = load_scene(tmp_path / "s.yaml")
    assert len(scene.movable) == n + 1
    assert all(scene.supporter_of(o) == "table" for o in scene.movable)
    _assert_on_table_outside_build_area(scene)


def test_cup_generator_capacity():
    assert len(generate_cup(MAX_CUP_OBJECTS // 2, 0).stacks) == MAX_CUP_OBJECTS // 2 + 1


@pytest.mark.parametrize("kind,args,stem", [
    ("blocksworld", ["--blocks", "7", "--seed", "4"], "blocks-gen-7-s4"),
    ("cup", ["--objects", "6", "--seed", "4"], "cup-gen-6-s4"),
])
def test_generators_byte_identical(tmp_path, kind, args, stem):
    for d in ("a", "b"):
        assert main(["generate", kind, *args, "--out", str(tmp_path / d)]) == 0
    for ext in ("pddl", "yaml"):
        a = (tmp_path / "a" / f"{stem}.{ext}").read_bytes()
        b = (tmp_path / "b" / f"{stem}.{ext}").read_bytes()
        assert a == b and len(a) > 100
    assert main(["generate", kind, *args[:-1], "5", "--out", str(tmp_path / "c")]) == 0
    assert {p.read_bytes() for p in (tmp_path / "c").iterdir()}.isdisjoint(
        {p.read_bytes() for p in (tmp_path / "a").iterdir()})


def test_scene_out_and_scene_command(tmp_path):
    assert main(["generate", "blocksworld", "--blocks", "3", "--out", str(tmp_path / "p"),
                 "--scene-out", str(tmp_path / "g")]) == 0
    assert (tmp_path / "p" / "blocks-gen-3-s0.pddl").is_file()
    assert (tmp_path / "g" / "blocks-gen-3-s0.yaml").is_file()
    out = tmp_path / "new" / "cup-6.yaml"
    assert main(["generate", "scene", str(CUP / "domain.pddl"), str(CUP / "cup-6.pddl"),
                 "--seed", "2", "--out", str(out)]) == 0
    assert set(load_scene(out, task=_task(CUP / "domain.pddl", CUP / "cup-6.pddl")).objects) == {
        "table", "c1", "c2", "k1", "b1", "b2", "cup"}


@pytest.mark.parametrize("argv,needle", [
    (["blocksworld", "--blocks", "0"], "--blocks must be between"),
    (["blocksworld", "--blocks", str(MAX_BLOCKS + 1)], "--blocks must be between"),
    (["blocksworld", "--blocks", "3", "--seed", "-1"], "--seed must be non-negative"),
    (["cup", "--objects", "0"], "--objects must be between"),
    (["cup", "--objects", "3", "--blocks", "1.5"], "--blocks is a probability"),
    (["cup", "--objects", "3", "--blocks", "nan"], "not a number"),
    (["cup", "--objects", "60"], "cannot lay out"),
    (["blocksworld", "--blocks", "x"], "invalid int value"),
    (["scene", str(REPO / "pddl" / "tower" / "domain.pddl"), str(REPO / "pddl" / "tower" / "tower-3.pddl")],
     "exactly one fixed object"),
])
def test_bad_arguments_exit_2_one_message(tmp_path, capsys, argv, needle):
    target = tmp_path / "out"
    target.mkdir()
    keep = target / "blocks-gen-3-s0.pddl"
    keep.write_text("old")
    extra = ["--out", str(target / "s.yaml" if argv[0] == "scene" else target)]
    try:
        rc = main(["generate", *argv, *extra])
    except SystemExit as e:  # argparse type errors
        rc = e.code
    err = capsys.readouterr().err
    assert rc == 2
    assert needle in err and "Traceback" not in err
    assert len([ln for ln in err.splitlines() if "error" in ln]) == 1
    assert keep.read_text() == "old" and sorted(p.name for p in target.iterdir()) == [keep.name]


def test_out_is_a_file_exit_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["generate", "cup", "--objects", "2", "--out", str(f)]) == 2
    assert "--out must be a directory" in capsys.readouterr().err
    assert f.read_text() == "x"


def _plan_and_validate(tmp_path, domain, problem, scene, *extra) -> dict:
    report = tmp_path / "r.json"
    assert main(["plan", str(domain), str(problem), "--scene", str(scene), *extra, "--levels", "end",
                 "--json", str(report), "--quiet"]) == 0
    assert main(["validate", str(domain), str(problem), "--scene", str(scene), str(report)]) == 0
    return json.loads(report.read_text())


def test_cup_3_plan_raises_the_cup(tmp_path):
    scene_path = GEOM / "cup-3.yaml"
    r = _plan_and_validate(tmp_path, CUP / "domain.pddl", CUP / "cup-3.pddl", scene_path,
                           "--objective", "cup-height")
    assert r["feasible"]
    cup0 = load_scene(scene_path).objects["cup"]
    z_final = r["final_poses"]["cup"][2]
    assert z_final > cup0.position[2] + 0.05  # on the block at least (0.1 m)
    assert any("cup" in a for a in r["plan"])
    # reachable: the plan's keyframes (every pick and place) are feasible on this scene
    prob = hybrid.load(CUP / "domain.pddl", CUP / "cup-3.pddl", scene=scene_path, objective="cup-height")
    be = prob.backend()
    sk = [prob.task.action_index(a) for a in r["plan"]]
    kf = be.keyframes(sk, be.end_state(sk))
    assert kf.feasible, kf.status


def test_blocks_4_plan_reaches_the_goal(tmp_path):
    """Blocksworld with its scene: the default (tower) objective scores the end
    geometry, but a skeleton may stop only in a goal state, so the plan reaches
    the symbolic goal (not necessarily by the fewest actions)."""
    domain, problem, scene_path = BW / "domain.pddl", BW / "blocks-4.pddl", GEOM / "blocks-4.yaml"
    r = _plan_and_validate(tmp_path, domain, problem, scene_path)
    assert r["feasible"]
    task = _task(domain, problem)
    state = task.init
    for a in r["plan"]:
        state = task.successor(state, task.action_index(a))
    assert task.is_goal(state)
    scene = load_scene(scene_path)
    poses = {n: _pose(row) for n, row in r["final_poses"].items()}
    goal = [("b4", "table"), ("b3", "b4"), ("b2", "b3"), ("b1", "b2")]
    for x, y in goal:  # the goal holds geometrically in the final poses
        (px, _), (py, yaw_y) = poses[x], poses[y]
        hx = scene.objects[x].height / 2
        top_y = py[2] + scene.objects[y].height / 2
        assert abs(px[2] - hx - top_y) < 2e-3, (x, y)
        c, s = math.cos(yaw_y), math.sin(yaw_y)
        d = np.array([[c, s], [-s, c]]) @ (px[:2] - py[:2])
        half = np.array(scene.objects[y].half_xy)
        assert (np.abs(d) <= half + 1e-6).all(), (x, y)


def test_blocks_4_shortest_plan_has_feasible_keyframes():
    """The scene is within the default robot's reach: the optimal symbolic plan
    (plain-PDDL best-first, 8 actions) has feasible keyframes (every pick and place
    configuration reached, collision-free) on geometry/blocks-4.yaml, and
    hybrid.validate accepts the report. (Its path level is feasible too, but takes
    ~8 s: too slow for this suite.)"""
    from hybrid.report import Solution

    domain, problem, scene_path = BW / "domain.pddl", BW / "blocks-4.pddl", GEOM / "blocks-4.yaml"
    plain = hybrid.plan(hybrid.load(domain, problem), seed=0)
    assert len(plain.plan) == 8
    prob = hybrid.load(domain, problem, scene=scene_path)
    be = prob.backend()
    sk = [prob.task.action_index(a) for a in plain.plan]
    end = be.end_state(sk)
    kf = be.keyframes(sk, end)
    assert end.feasible and kf.feasible, kf.status
    sol = Solution(plan=list(plain.plan), skeleton=sk, levels_run=("end", "keyframes"),
                   end=end, keyframes=kf)
    v = hybrid.validate(domain, problem, sol.to_json(), scene=scene_path)
    assert v.valid, v.reasons


@pytest.mark.parametrize("init,needle", [
    ("(holding b1) (on b2 table) (clear b2)", "held initially"),
    ("(handempty) (on b1 table) (on b2 b1) (on b3 b1) (clear b2) (clear b3)", "carries both"),
    ("(handempty) (on b1 table) (on b2 table) (on b3 b1) (on b3 b2) (clear b3)", "rests on 2 objects"),
])
def test_scene_command_rejects_what_it_cannot_build(tmp_path, capsys, init, needle):
    objs = "b1 b2 b3" if "b3" in init else "b1 b2"
    prob = tmp_path / "p.pddl"
    prob.write_text(f"(define (problem p) (:domain blocksworld) (:objects table - surface {objs} - block)"
                    f" (:init {init}) (:goal (handempty)))")
    out = tmp_path / "s.yaml"
    assert main(["generate", "scene", str(BW / "domain.pddl"), str(prob), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and str(prob) in err
    assert not out.exists()


def test_validator_accepts_equal_cubes_slightly_offset():
    from hybrid.validation import check_configuration

    scene = load_scene(GEOM / "blocks-3.yaml")
    poses = {"b1": [0.9, 0.0, 0.65, 1, 0, 0, 0], "b3": [0.91, 0.01, 0.75, 1, 0, 0, 0]}
    reasons, _ = check_configuration(scene, poses)  # b3's centre is 4 cm inside b1's top
    assert reasons == []
