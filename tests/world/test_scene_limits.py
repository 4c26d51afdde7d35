"""Hostile scene files (issue 19): every one is ONE SceneError naming the file,
the line or field and what was expected -- never a crash, a traceback, a runaway
process or a silent coercion."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import hybrid.world.scene as scene_mod
from hybrid.errors import SceneError
from hybrid.world import load_scene

REPO = Path(__file__).resolve().parents[2]

TABLE = "  table: {shape: box, size: [2.0, 2.0, 0.04], position: [0, 0, 0.58], fixed: true}\n"


def _scene(tmp_path, objects: str, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text("robot: default\nobjects:\n" + TABLE + objects)
    return p


def _err(path, **kw) -> SceneError:
    with pytest.raises(SceneError) as exc:
        load_scene(path, **kw)
    assert Path(exc.value.file) == Path(path)
    return exc.value


@pytest.mark.parametrize("value", ["1e300", "1e200", "-2e4"])
def test_huge_magnitudes_are_refused_before_fcl(tmp_path, value):
    # 1e300 used to segfault inside fcl (rc 139, no output)
    p = _scene(tmp_path, f"  c1: {{shape: cylinder, size: [0.05, 0.2], position: [{value}, 0, 0.7]}}\n")
    e = _err(p)
    assert e.field == "objects.c1.position[0]" and e.line == 4
    assert "1e+04" in e.message or "10000" in e.message


def test_huge_size_is_refused_in_the_cli(tmp_path, capsys):
    p = _scene(tmp_path, "  c1: {shape: cylinder, size: [1e300, 0.2], position: [0, 0, 0.7]}\n")
    r = subprocess.run([sys.executable, "-c", ("import sys; from hybrid.cli import main; "
                                               "sys.exit(main(sys.argv[1:]))"), "check", str(REPO / "pddl/tower/domain.pddl"),
                        str(REPO / "pddl/tower/tower-3.pddl"), "--scene", str(p)],
                       check=False, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "objects.c1.size" in r.stderr


@pytest.mark.parametrize("field, text", [
    ("objects.c1.size[0]", "  c1: {shape: cylinder, size: [true, 0.2], position: [0, 0, 0.7]}\n"),
    ("objects.c1.position[2]", "  c1: {shape: cylinder, size: [0.05, 0.2], position: [0, 0, '0.7']}\n"),
    ("objects.c1.fixed", "  c1: {shape: cylinder, size: [0.05, 0.2], position: [0, 0, 0.7], fixed: 'no'}\n"),
    ("objects.c1.fixed", "  c1: {shape: cylinder, size: [0.05, 0.2], position: [0, 0, 0.7], fixed: 0}\n"),
])
def test_strict_types(tmp_path, field, text):
    # [true, 0.2] was coerced to radius 1.0, fixed: 'no' to false
    e = _err(_scene(tmp_path, text))
    assert e.field == field and e.line == 4
    assert "got" in e.message


def test_an_int_is_still_a_number(tmp_path):
    s = load_scene(_scene(tmp_path, "  c1: {shape: cylinder, size: [0.05, 0.2], position: [0, 0, 0.7]}\n"))
    assert s.objects["c1"].position[0] == 0.0


def test_a_small_alias_is_fine(tmp_path):
    s = load_scene(_scene(tmp_path, "  c1: {shape: cylinder, size: &s [0.05, 0.2], position: [0, 0, 0.7]}\n"
                                    "  c2: {shape: cylinder, size: *s, position: [0.5, 0, 0.7]}\n"))
    assert s.objects["c2"].size == (0.05, 0.2)


_BOMB = r'''
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))  # 2 GiB: the bomb wanted 23+
from hybrid.errors import SceneError
from hybrid.world import load_scene
try:
    load_scene(sys.argv[1])
except SceneError as e:
    print("SceneError:", e)
'''


def _bomb(levels: int = 9, in_field: bool = False) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    body = "\n".join("  " + ln for ln in lines)
    if in_field:
        return ("robot: default\nbomb:\n" + body + "\nobjects:\n"
                f"  c1: {{shape: cylinder, size: *a{levels - 1}, position: [0, 0, 0.7]}}\n")
    return "robot: default\nobjects: {}\nbomb:\n" + body + "\n"


@pytest.mark.parametrize("in_field", [False, True])
def test_alias_bomb_is_refused_under_a_memory_limit(tmp_path, in_field):
    p = tmp_path / "bomb.yaml"
    p.write_text(_bomb(in_field=in_field))
    assert p.stat().st_size < 2000
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", _BOMB, str(p)], check=False, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "SceneError:" in r.stdout and "aliases expand to more than" in r.stdout, r.stdout
    assert time.monotonic() - t0 < 60


def test_deep_nesting_is_one_error(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text("objects: " + "[" * 100_000 + "]" * 100_000 + "\n")
    e = _err(p)
    assert "nested deeper than" in e.message and e.line == 1


def test_names_are_checked_before_geometry(tmp_path):
    # a scene object that is not in the problem AND floats: the name is what is wrong
    p = _scene(tmp_path, "  c1: {shape: cylinder, size: [0.05, 0.2], position: [0, 0, 0.7]}\n"
                         "  zz: {shape: cylinder, size: [0.05, 0.2], position: [0.5, 0, 3.0]}\n")
    e = _err(p, task={"table": "table", "c1": "piece"})
    assert "not in the PDDL problem: zz" in e.message


def test_support_check_is_near_linear(tmp_path, monkeypatch):
    n = 1600  # 40 x 40 pieces on one table: all pairs would be 2.5M rests_on calls
    rows = [f"  c{i}: {{shape: cylinder, size: [0.01, 0.1], position: "
            f"[{-0.95 + 0.048 * (i % 40):.4f}, {-0.95 + 0.048 * (i // 40):.4f}, 0.65]}}\n"
            for i in range(n)]
    p = _scene(tmp_path, "".join(rows))
    calls = [0]
    orig = scene_mod.rests_on

    def counting(*a, **kw):
        calls[0] += 1
        return orig(*a, **kw)

    monkeypatch.setattr(scene_mod, "rests_on", counting)
    s = load_scene(p)
    assert len(s.objects) == n + 1
    assert calls[0] < 20 * n, calls[0]


def test_support_grid_finds_what_all_pairs_finds(tmp_path):
    # boards on two posts, a yawed box, a tilted supporter: the grid misses none
    text = textwrap.dedent("""\
      p1: {shape: box, size: [0.04, 0.04, 0.2], position: [0.0, 0, 0.7], fixed: true}
      p2: {shape: box, size: [0.04, 0.04, 0.2], position: [0.3, 0, 0.7], fixed: true}
      b: {shape: box, size: [0.4, 0.05, 0.02], position: [0.15, 0, 0.81], yaw: 0.0}
      y: {shape: box, size: [0.5, 0.1, 0.02], position: [-0.6, 0, 0.61], yaw: 0.7}
      c: {shape: cylinder, size: [0.02, 0.1], position: [-0.45, 0.12, 0.67]}
    """)
    s = load_scene(_scene(tmp_path, textwrap.indent(text, "  ")))
    grid = scene_mod._SupportGrid(s.objects, scene_mod.CONTACT_TOL)
    for name, o in s.objects.items():
        full = scene_mod._supporter(o, s.objects, scene_mod.CONTACT_TOL)
        fast = scene_mod._supporter(o, s.objects, scene_mod.CONTACT_TOL, grid.near(o))
        assert full == fast, name
    assert s.supporter_of("c") == "y" and s.supporter_of("b") in ("p1", "p2")


def test_a_scene_far_larger_than_its_problem_is_refused_before_parsing(tmp_path):
    # a 100k-object scene for a 6-object problem took 15+ minutes, then 90 s
    p = tmp_path / "big.yaml"
    p.write_text("robot: default\nobjects:\n" + TABLE + "".join(
        f"  c{i}: {{shape: cylinder, size: [0.0005, 0.2], position: [0, 0, 0.7]}}\n"
        for i in range(20_000)))  # ~1.4 MB
    t0 = time.monotonic()
    e = _err(p, task={f"c{i}": "piece" for i in range(6)})
    assert time.monotonic() - t0 < 1.0
    assert "MiB are refused" in e.message
    assert scene_mod.scene_byte_limit({f"c{i}": "piece" for i in range(1000)}) > 2 * 2**20
