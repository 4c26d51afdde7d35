"""The tower generator: determinism, the paper's distribution, valid PDDL + scene."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid.cli import main
from hybrid.world import load_scene
from hybrid.world.tower import draw_pieces, generate_tower

REPO = Path(__file__).resolve().parents[2]
DOMAIN = REPO / "pddl" / "tower" / "domain.pddl"


def test_same_seed_byte_identical(tmp_path):
    for d in ("a", "b"):
        assert main(["generate", "tower", "--objects", "9", "--seed", "4", "--out", str(tmp_path / d)]) == 0
    for ext in ("pddl", "yaml"):
        a = (tmp_path / "a" / f"tower-9-s4.{ext}").read_bytes()
        b = (tmp_path / "b" / f"tower-9-s4.{ext}").read_bytes()
        assert a == b and len(a) > 100
    assert generate_tower(9, 5).scene != generate_tower(9, 4).scene


def test_default_count_is_10_plus_rnd20():
    counts = {len(draw_pieces(np.random.default_rng(s), None)) for s in range(60)}
    assert min(counts) >= 10 and max(counts) <= 29 and len(counts) > 8


def test_distribution_matches_paper():
    pieces = draw_pieces(np.random.default_rng(0), 4000)
    cyl = [p for p in pieces if p.kind == "cylinder"]
    boards = [p for p in pieces if p.kind == "board"]
    assert abs(len(cyl) / len(pieces) - 0.6) < 0.03
    assert all(p.size == (0.05, 0.2) for p in cyl)
    sx = np.array([p.size[0] for p in boards])
    sy = np.array([p.size[1] for p in boards])
    assert sx.min() >= 0.1 and sx.max() <= 0.4 and abs(sx.mean() - 0.25) < 0.01
    assert sy.min() >= 0.1 and sy.max() <= 0.7 and abs(sy.mean() - 0.4) < 0.02
    assert all(p.size[2] == 0.02 for p in boards)


def test_blocks_option():
    pieces = draw_pieces(np.random.default_rng(1), 2000, blocks=0.3)
    k = [p for p in pieces if p.kind == "block"]
    assert abs(len(k) / 2000 - 0.3) < 0.04
    assert all(p.size[0] == p.size[1] == p.size[2] for p in k)
    inst = generate_tower(12, 1, blocks=0.5)
    assert "- block" in inst.pddl and "k1" in inst.scene


@pytest.mark.parametrize("n,seed,blocks", [(6, 0, 0.0), (25, 3, 0.0), (14, 2, 0.4)])
def test_generated_instance_parses_and_scene_loads(tmp_path, n, seed, blocks):
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import get_environment

    get_environment().credits_stream = None
    inst = generate_tower(n, seed, blocks)
    (tmp_path / "p.pddl").write_text(inst.pddl)
    (tmp_path / "s.yaml").write_text(inst.scene)
    problem = PDDLReader().parse_problem(str(DOMAIN), str(tmp_path / "p.pddl"))
    objs = {o.name: o.type.name for o in problem.all_objects}
    scene = load_scene(tmp_path / "s.yaml", task=objs)  # cross-check both ways
    assert set(scene.objects) == set(objs)
    pieces = [o for o in scene.objects.values() if not o.fixed]
    assert len(pieces) == n
    for o in pieces:  # every piece rests on the side table
        assert scene.supporter_of(o.name) == "side"
        assert abs(o.bottom_z - 0.6) < 1e-9
    posts = [x for x, t in objs.items() if t in ("cylinder", "block")]
    lt = [f for f in problem.initial_values if f.is_fluent_exp() and f.fluent().name == "lt"
          and problem.initial_values[f].is_true()]
    assert len(lt) == len(posts) * (len(posts) - 1) // 2
    assert problem.initial_values[problem.fluent("build-on")(problem.object("target"))].is_true()


def test_committed_instances_load():
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import get_environment

    get_environment().credits_stream = None
    for name in ("tower-3", "tower-6-s0", "tower-12-s0", "tower-25-s0"):
        problem = PDDLReader().parse_problem(str(DOMAIN), str(REPO / "pddl" / "tower" / f"{name}.pddl"))
        objs = {o.name: o.type.name for o in problem.all_objects}
        scene = load_scene(REPO / "geometry" / f"{name}.yaml", task=objs)
        assert set(scene.objects) == set(objs)
    for n in (6, 12, 25):  # committed files are exactly what the generator writes
        inst = generate_tower(n, 0)
        assert (REPO / "pddl" / "tower" / f"{inst.name}.pddl").read_text() == inst.pddl
        assert (REPO / "geometry" / f"{inst.name}.yaml").read_text() == inst.scene


@pytest.mark.parametrize("args", [
    ["--objects", "0"], ["--objects", "-3"], ["--blocks", "1.5"], ["--blocks", "nan"],
    ["--seed", "-1"], ["--objects", "400"], ["--objects", "100000000"], ["--objects", "x"],
])
def test_bad_generate_args_exit_2(tmp_path, args):
    r = subprocess.run([sys.executable, "-m", "hybrid", "generate", "tower", "--out", str(tmp_path), *args],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_out_is_a_file_exit_2(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["generate", "tower", "--objects", "3", "--out", str(f)]) == 2
    assert f.read_text() == "x"


def test_existing_files_replaced_atomically(tmp_path):
    stale = tmp_path / "tower-4-s1.pddl"
    stale.write_text("old")
    assert main(["generate", "tower", "--objects", "4", "--seed", "1", "--out", str(tmp_path)]) == 0
    assert stale.read_text() == generate_tower(4, 1).pddl
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tower-4-s1.pddl", "tower-4-s1.yaml"]  # no temp files


def test_scene_out_directory(tmp_path):
    assert main(["generate", "tower", "--seed", "3", "--out", str(tmp_path / "p"),
                 "--scene-out", str(tmp_path / "g")]) == 0
    (pddl,) = (tmp_path / "p").iterdir()
    (scene,) = (tmp_path / "g").iterdir()
    assert pddl.stem == scene.stem and pddl.suffix == ".pddl" and scene.suffix == ".yaml"
    n = int(pddl.stem.split("-")[1])
    assert 10 <= n <= 29 and pddl.stem == f"tower-{n}-s3"


def test_shelf_packing_fallback_is_valid(tmp_path):
    """When random placement finds no spot, shelves pack the pieces without overlap."""
    from hybrid.world.tower import _shelf_layout, scene_text

    pieces = draw_pieces(np.random.default_rng(5), 45)
    poses = _shelf_layout(pieces)
    assert poses is not None
    p = tmp_path / "s.yaml"
    p.write_text(scene_text(pieces, poses, "shelf test"))
    scene = load_scene(p)  # no overlaps (fcl), everything rests on the side table
    assert all(scene.supporter_of(x.name) == "side" for x in pieces)
    assert _shelf_layout(draw_pieces(np.random.default_rng(5), 200)) is None  # cannot fit: honest failure
