"""Obstacles and abstract objects (issue 17, item 5): a fixed scene object the
problem does not name is an obstacle (collided, never moved), a PDDL object that
appears in no kinematic relation, or whose type is declared abstract, needs no
geometry."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hybrid.errors import PDDLError, SceneError
from hybrid.symbolic import load_task
from hybrid.world import load_scene

ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT.parent / "shared" / "cases"
DOMAIN = (ROOT / "pddl/blocksworld/domain.pddl").read_text()
SCENE = (ROOT / "geometry/blocks-3.yaml").read_text()
PROBLEM = (ROOT / "pddl/blocksworld/blocks-3.pddl").read_text()


def _files(tmp_path: Path, domain: str = DOMAIN, problem: str = PROBLEM, scene: str = SCENE):
    d, p, s = tmp_path / "domain.pddl", tmp_path / "problem.pddl", tmp_path / "scene.yaml"
    d.write_text(domain)
    p.write_text(problem)
    s.write_text(scene)
    return d, p, s


WALL = "  wall: {shape: box, size: [0.05, 0.6, 0.5], position: [0.4, 0.6, 0.85], fixed: true}\n"


def test_a_fixed_scene_object_not_in_the_problem_is_an_obstacle(tmp_path):
    d, p, s = _files(tmp_path, scene=SCENE + WALL)
    task = load_task(d, p)
    scene = load_scene(s, task)
    assert "wall" in scene.objects and "wall" not in task.objects
    from hybrid.motion.skeleton import bodies_from_scene

    assert "wall" in {b.name for b in bodies_from_scene(scene)}  # KOMO collides with it


def test_a_movable_scene_object_not_in_the_problem_is_refused_with_the_fix(tmp_path):
    d, p, s = _files(tmp_path, scene=SCENE + WALL.replace(", fixed: true", ""))
    with pytest.raises(SceneError, match=r"not in the PDDL problem: wall.*fixed: true") as e:
        load_scene(s, load_task(d, p))
    assert e.value.field == "objects.wall"


COLOR_DOMAIN = DOMAIN.replace("surface block - thing)", "surface block - thing\n          color)").replace(
    "(movable ?x - block))", "(movable ?x - block)\n    (color-of ?x - block ?c - color))")
COLOR_PROBLEM = PROBLEM.replace("b1 b2 b3 - block)", "b1 b2 b3 - block\n            red blue - color)").replace(
    "(clear b2) (clear b3))", "(clear b2) (clear b3) (color-of b1 red) (color-of b2 blue))")


def test_objects_in_no_kinematic_relation_need_no_geometry(tmp_path):
    d, p, s = _files(tmp_path, COLOR_DOMAIN, COLOR_PROBLEM)
    task = load_task(d, p)
    assert task.geometric_objects == {"table", "b1", "b2", "b3"}
    load_scene(s, task)  # red and blue have none: accepted


def test_a_block_without_geometry_is_still_refused(tmp_path):
    scene = "\n".join(line for line in SCENE.splitlines() if not line.strip().startswith("b3:")) + "\n"
    d, p, s = _files(tmp_path, scene=scene)
    with pytest.raises(SceneError, match="without geometry: b3"):
        load_scene(s, load_task(d, p))


def test_declared_abstract_objects_must_not_have_geometry(tmp_path):
    dom = COLOR_DOMAIN.replace(";; hybrid: fixed surface", ";; hybrid: fixed surface\n;; hybrid: abstract color")
    scene = SCENE + "  red: {shape: box, size: [0.1, 0.1, 0.1], position: [0.0, 0.0, 0.05], fixed: true}\n"
    d, p, s = _files(tmp_path, dom, COLOR_PROBLEM, scene)
    task = load_task(d, p)
    assert task.abstract_objects == {"red", "blue"}
    with pytest.raises(SceneError, match="declares abstract") as e:
        load_scene(s, task)
    assert e.value.field == "objects.red"


def test_abstract_declarations_are_checked_against_the_domain(tmp_path):
    dom = DOMAIN.replace(";; hybrid: fixed surface", ";; hybrid: fixed surface\n;; hybrid: abstract colour")
    d, p, _ = _files(tmp_path, dom)
    with pytest.raises(PDDLError, match="no type 'colour'") as e:
        load_task(d, p)
    assert e.value.line == 12
    dom = DOMAIN.replace(";; hybrid: fixed surface", ";; hybrid: fixed surface\n;; hybrid: abstract surface")
    d, p, _ = _files(tmp_path, dom)
    with pytest.raises(PDDLError, match="both fixed"):
        load_task(d, p)


@pytest.mark.skipif(not (CASES / "shelf").is_dir(), reason="shared cases not present")
def test_the_shelf_with_a_wall_obstacle_plans_and_validates(tmp_path):
    """The user's case: the wall had to be declared a PDDL object; now it is an obstacle."""
    out = tmp_path / "r.json"
    dom, prob, scene = CASES / "shelf/domain.pddl", CASES / "shelf/shelf-3.pddl", CASES / "shelf/shelf-3-wall.yaml"
    run = [sys.executable, "-m", "hybrid"]
    r = subprocess.run(run + ["plan", str(dom), str(prob), "--scene", str(scene), "--levels", "path",
                              "--time-limit", "30", "--json", str(out)], check=False, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    v = subprocess.run(run + ["validate", str(dom), str(prob), str(out), "--scene", str(scene)],
                       check=False, capture_output=True, text=True, timeout=300)
    assert v.returncode == 0 and v.stdout.startswith("valid"), v.stdout + v.stderr
