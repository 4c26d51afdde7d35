"""Scene files: valid files load with the documented conventions; every kind of
bad input gives ONE SceneError naming the file and the field (exit 2 in the CLI)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid.cli import main
from hybrid.errors import SceneError
from hybrid.world import load_scene

REPO = Path(__file__).resolve().parents[2]
DOMAIN = REPO / "pddl" / "tower" / "domain.pddl"

GOOD = """\
robot: default
objects:
  side: {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true}
  target: {shape: box, size: [1.0, 1.0, 0.04], position: [0.6, 0.0, 0.58], fixed: true}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [-1.0, 0.3, 0.7]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [-1.0, -0.3, 0.7], yaw: 0.3}
  b1: {shape: box, size: [0.3, 0.5, 0.02], position: [-1.5, 0.0, 0.61], quaternion: [1, 0, 0, 0.2]}
"""


def write(tmp_path, text: str, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def err_of(path, **kw) -> SceneError:
    with pytest.raises(SceneError) as exc:
        load_scene(path, **kw)
    e = exc.value
    assert Path(e.file) == Path(path)
    assert str(path) in str(e)
    return e


def test_good_scene_conventions(tmp_path):
    s = load_scene(write(tmp_path, GOOD))
    c1, b1, side = s.objects["c1"], s.objects["b1"], s.objects["side"]
    assert c1.height == pytest.approx(0.2) and c1.top_z == pytest.approx(0.8) and c1.radius == 0.05
    assert c1.half_xy == (0.05, 0.05)
    assert b1.half_xy == (0.15, 0.25) and b1.radius == pytest.approx(np.hypot(0.15, 0.25))
    assert b1.yaw == pytest.approx(2 * np.arctan2(0.2, 1.0))
    assert s.objects["c2"].yaw == pytest.approx(0.3)
    np.testing.assert_allclose(np.linalg.norm(b1.quaternion), 1.0)
    assert side.fixed and not c1.fixed and s.movable == ["c1", "c2", "b1"]
    assert s.supporter_of("c1") == "side"
    assert s.robot.name == "default" and s.robot.n == 7 and s.robot.gripper == "gripper"


def test_board_on_two_posts_rests_on_both(tmp_path):
    text = GOOD + "  b2: {shape: box, size: [0.4, 0.1, 0.02], position: [-1.0, 0.0, 0.81]}\n"
    text = text.replace("[-1.0, -0.3, 0.7], yaw: 0.3", "[-1.0, -0.15, 0.7]").replace("[-1.0, 0.3, 0.7]", "[-1.0, 0.15, 0.7]")
    text = text.replace("size: [0.4, 0.1, 0.02]", "size: [0.1, 0.4, 0.02]")
    s = load_scene(write(tmp_path, text))
    assert s.supporter_of("b2") in ("c1", "c2")


@pytest.mark.parametrize("old,new,field,words", [
    ("size: [0.05, 0.2], position: [-1.0, 0.3, 0.7]", "position: [-1.0, 0.3, 0.7]", "objects.c1.size", "missing"),
    ("c1: {shape: cylinder", "c1: {shape: cone", "objects.c1.shape", "cone"),
    ("[0.05, 0.2], position: [-1.0, 0.3", "[0.0, 0.2], position: [-1.0, 0.3", "objects.c1.size", "positive"),
    ("[0.05, 0.2], position: [-1.0, 0.3", "[-0.05, 0.2], position: [-1.0, 0.3", "objects.c1.size", "positive"),
    ("[0.05, 0.2], position: [-1.0, 0.3", "[.nan, 0.2], position: [-1.0, 0.3", "objects.c1.size[0]", "finite"),
    ("[0.05, 0.2], position: [-1.0, 0.3", "[.inf, 0.2], position: [-1.0, 0.3", "objects.c1.size[0]", "finite"),
    ("[0.05, 0.2], position: [-1.0, 0.3", "[0.05, 0.2, 0.1], position: [-1.0, 0.3", "objects.c1.size", "radius, height"),
    ("[0.3, 0.5, 0.02]", "[0.3, 0.5]", "objects.b1.size", "3 numbers"),
    ("position: [-1.0, 0.3, 0.7]", "position: [-1.0, 0.3]", "objects.c1.position", None),
    ("position: [-1.0, 0.3, 0.7]", "position: [-1.0, .nan, 0.7]", "objects.c1.position[1]", "finite"),
    ("yaw: 0.3", "yaw: 0.3, quaternion: [1, 0, 0, 0]", "objects.c2", "not both"),
    ("quaternion: [1, 0, 0, 0.2]", "quaternion: [0, 0, 0, 0]", "objects.b1.quaternion", "non-zero"),
    ("yaw: 0.3", "yaw: 0.3, colour: [1, 0, 0]", "objects.c2.colour", "unknown field"),
    ("yaw: 0.3", "yaw: 0.3, color: [2, 0, 0]", "objects.c2.color", "color"),
    ("fixed: true}\n  target", "fixed: maybe}\n  target", "objects.side.fixed", None),
    ("robot: default", "robot: r2d2", "robot", "unknown robot"),
])
def test_bad_fields(tmp_path, old, new, field, words):
    assert old in GOOD
    p = write(tmp_path, GOOD.replace(old, new, 1))
    e = err_of(p)
    assert e.field == field, str(e)
    assert e.line is not None and 1 <= e.line <= GOOD.count("\n") + 1
    if words:
        assert words in str(e)


def test_object_name_clashes_with_robot_frame(tmp_path):
    e = err_of(write(tmp_path, GOOD.replace("  c2:", "  elbow:")))
    assert e.field == "objects.elbow" and "robot frame" in e.message and e.line == 6


def test_duplicate_object_is_an_error(tmp_path):
    e = err_of(write(tmp_path, GOOD + "  c1: {shape: cylinder, size: [0.05, 0.2], position: [-1.2, 0.3, 0.7]}\n"))
    assert "duplicate key 'c1'" in e.message and "line 5" in e.message and e.line == 8 and e.field == "objects.c1"


def test_missing_objects_section(tmp_path):
    e = err_of(write(tmp_path, "robot: default\n"))
    assert e.field == "objects" and "missing" in str(e)


def test_interpenetrating_objects(tmp_path):
    p = write(tmp_path, GOOD.replace("[-1.0, -0.3, 0.7], yaw: 0.3", "[-1.0, 0.33, 0.7]"))
    e = err_of(p)
    assert "interpenetrates" in e.message and e.field.startswith("objects.c")
    assert e.line == 6


def test_floating_and_sunk_objects(tmp_path):
    e = err_of(write(tmp_path, GOOD.replace("[-1.0, 0.3, 0.7]", "[-1.0, 0.3, 0.75]")))
    assert "floats" in e.message and e.field == "objects.c1.position" and e.line == 5
    e = err_of(write(tmp_path, GOOD.replace("[-1.0, 0.3, 0.7]", "[3.0, 0.3, 0.7]")))  # beside every table
    assert "floats" in e.message
    e = err_of(write(tmp_path, GOOD.replace("[-1.0, 0.3, 0.7]", "[-1.0, 0.3, 0.68]")))  # sunk into the table
    assert e.field == "objects.c1.position"


ROBOT = """\
robot:
  name: arm
  gripper: hand
  joints:
    - {name: base, type: planar, limits: [[-1, 1], [-1, 1], [-3, 3]]}
    - {name: lift, type: prismatic, parent: base, axis: [0, 0, 1], limits: [[0.2, 2.0]], home: [1.0]}
    - {name: j1, type: revolute, parent: lift, axis: [0, 1, 0], limits: [[-2, 2]]}
    - {name: hand, type: fixed, parent: j1, origin: {xyz: [0.5, 0, 0]}}
objects:
  side: {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true}
"""


def test_inline_robot(tmp_path):
    s = load_scene(write(tmp_path, ROBOT))
    assert s.robot.name == "arm" and s.robot.n == 5
    np.testing.assert_allclose(s.robot.home(), [0, 0, 0, 1.0, 0])


@pytest.mark.parametrize("old,new,field,words", [
    ("limits: [[-2, 2]]", "limits: [[2, -2]]", "robot.joints[2].limits", "inverted"),
    ("limits: [[-2, 2]]", "limits: [[-2, 2], [0, 1]]", "robot.joints[2].limits", "1 DOFs"),
    ("home: [1.0]", "home: [3.0]", "robot.joints[1].home", "outside"),
    ("type: revolute", "type: spherical", "robot.joints[2].type", "spherical"),
    ("axis: [0, 1, 0]", "axis: [0, 0, 0]", "robot.joints[2].axis", "non-zero"),
    ("parent: j1", "parent: nowhere", "robot", "nowhere"),
    ("gripper: hand", "gripper: claw", "robot", "claw"),
    ("{name: lift,", "{name: base,", "robot", "duplicate"),
    ("    - {name: base, type: planar", "    - {type: planar", "robot.joints[0].name", "missing"),
])
def test_bad_robot(tmp_path, old, new, field, words):
    assert old in ROBOT
    e = err_of(write(tmp_path, ROBOT.replace(old, new, 1)))
    assert e.field == field, str(e)
    assert words in str(e)
    assert e.line is not None


def test_bad_robot_file(tmp_path):
    (tmp_path / "bot.yaml").write_text("name: bot\ngripper: g\njoints:\n  - {name: g, type: revolute, limits: [[1, -1]]}\n")
    e = None
    with pytest.raises(SceneError) as exc:
        load_scene(write(tmp_path, GOOD.replace("robot: default", "robot: bot.yaml")))
    e = exc.value
    assert Path(e.file) == tmp_path / "bot.yaml" and e.field == "joints[0].limits" and e.line == 4


def test_unreadable_files(tmp_path):
    e = err_of(tmp_path / "nope.yaml")
    assert "not found" in e.message
    d = tmp_path / "dir.yaml"
    d.mkdir()
    assert "directory" in err_of(d).message
    b = tmp_path / "bin.yaml"
    b.write_bytes(b"\xff\xfe\x00garbage")
    assert "cannot read" in err_of(b).message
    if os.geteuid() != 0:  # root reads anything
        p = write(tmp_path, GOOD, "locked.yaml")
        p.chmod(0)
        try:
            assert "cannot read" in err_of(p).message
        finally:
            p.chmod(0o644)


def test_not_yaml(tmp_path):
    e = err_of(write(tmp_path, "objects:\n  c1: {shape: box, size: [1, 2\n  c2: ]]\n"))
    assert "not valid YAML" in e.message and e.line is not None
    e = err_of(write(tmp_path, "- just\n- a list\n"))
    assert "mapping" in e.message
    e = err_of(write(tmp_path, ""))
    assert "mapping" in e.message


def test_cross_check_with_task(tmp_path):
    p = write(tmp_path, GOOD)
    objs = {"side": "table", "target": "table", "c1": "cylinder", "c2": "cylinder", "b1": "board"}
    assert set(load_scene(p, task=objs).objects) == set(objs)
    e = err_of(p, task={**objs, "c3": "cylinder"})
    assert "without geometry" in e.message and "c3" in e.message and e.field == "objects"
    e = err_of(p, task={k: v for k, v in objs.items() if k != "b1"})
    assert "not in the PDDL problem" in e.message and e.field == "objects.b1"

    class OnlyGeometric:  # a task that says which objects need geometry
        objects = {**objs, "robot-arm": "agent"}
        geometric_objects = set(objs)

    load_scene(p, task=OnlyGeometric())


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hybrid", *args], capture_output=True, text=True, timeout=120, cwd=REPO)


def test_hybrid_check_accepts_generated_instance_and_rejects_bad_scene(tmp_path, capsys):
    assert main(["generate", "tower", "--objects", "5", "--seed", "2", "--out", str(tmp_path)]) == 0
    pddl, scene = tmp_path / "tower-5-s2.pddl", tmp_path / "tower-5-s2.yaml"
    capsys.readouterr()
    assert main(["check", str(DOMAIN), str(pddl), "--scene", str(scene)]) == 0
    assert "OK" in capsys.readouterr().out
    # a PDDL object without geometry, an object not resting where the problem says, a bad size
    text = scene.read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("  c1:")]
    write(tmp_path, "\n".join(lines) + "\n", "missing.yaml")
    c1_line = next(ln for ln in text.splitlines() if ln.startswith("  c1:"))
    # c1 now stands on the target table, while the problem says (on c1 side)
    moved = text.replace(c1_line, "  c1: {shape: cylinder, size: [0.05, 0.2], position: [0.6, 0.0, 0.7]}")
    write(tmp_path, moved, "moved.yaml")
    write(tmp_path, text.replace("size: [0.05, 0.2]", "size: [0.05, -0.2]", 1), "neg.yaml")
    for bad, words in (("missing.yaml", "without geometry"), ("moved.yaml", "is on 'side'"), ("neg.yaml", "positive")):
        assert main(["check", str(DOMAIN), str(pddl), "--scene", str(tmp_path / bad)]) == 2
        err = capsys.readouterr().err
        assert str(tmp_path / bad) in err and words in err and len(err.strip().splitlines()) == 1
    # and through a real process: exit code 2, one line, no traceback
    r = _cli("check", str(DOMAIN), str(pddl), "--scene", str(tmp_path / "neg.yaml"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "objects.c" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
