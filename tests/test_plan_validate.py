"""End to end through the API and the CLI: plan a small tower, validate it
independently, and check that the validator rejects broken reports."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.validation import validate

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


@pytest.fixture(scope="module")
def report():
    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    sol = hybrid.plan(problem, search="mcts", search_options=["rollouts=40"], seed=0, levels="end")
    assert sol.feasible
    return sol.to_json()


def test_report_has_schema_fields(report):
    for key in ("plan", "feasible", "objective", "levels", "search", "final_poses", "versions", "seed"):
        assert key in report
    assert report["levels"]["end"]["feasible"] is True
    assert all(a.startswith("(") and a.endswith(")") for a in report["plan"])
    assert report["search"]["strategy"] == "mcts"
    # the tower reward r = 10 h + S, so a feasible tower of >= 1 piece scores >= 20 - f
    assert report["objective"] > 15


def test_validator_accepts_planned_tower(report):
    res = validate(DOMAIN, PROBLEM, report, scene=SCENE)
    assert res.valid, res.reasons
    assert res.checks["plan"]["valid"]


def _placed(report):
    return [a.split()[1] for a in report["plan"] if a.startswith("(place")]


def test_validator_rejects_floating_object(report):
    bad = copy.deepcopy(report)
    top = _placed(report)[-1]
    bad["final_poses"][top][2] += 0.05
    res = validate(DOMAIN, PROBLEM, bad, scene=SCENE)
    assert not res.valid
    assert any("floats" in r and top in r for r in res.reasons)


def test_validator_rejects_interpenetration(report):
    bad = copy.deepcopy(report)
    top = _placed(report)[-1]
    bad["final_poses"][top][2] -= 0.01
    res = validate(DOMAIN, PROBLEM, bad, scene=SCENE)
    assert any("interpenetrate" in r for r in res.reasons)


def test_validator_rejects_unstable_overhang(report):
    bad = copy.deepcopy(report)
    first = _placed(report)[0]
    # shift the whole tower above the first piece far sideways: it no longer rests on it
    for name in _placed(report)[1:]:
        bad["final_poses"][name][0] += 0.5
    res = validate(DOMAIN, PROBLEM, bad, scene=SCENE)
    assert not res.valid
    assert any("floats" in r or "not statically stable" in r for r in res.reasons), res.reasons
    assert first  # the base stays where it was


def test_validator_rejects_symbolically_wrong_plan(report):
    bad = copy.deepcopy(report)
    bad["plan"] = list(reversed(report["plan"]))
    res = validate(DOMAIN, PROBLEM, bad, scene=SCENE)
    assert not res.valid
    assert any("unified-planning rejects" in r for r in res.reasons)


def test_cli_plan_then_validate(tmp_path):
    out = tmp_path / "r.json"
    cmd = [sys.executable, "-m", "hybrid", "plan", str(DOMAIN), str(PROBLEM), "--scene", str(SCENE),
           "--levels", "end", "--search-opt", "rollouts=30", "--json", str(out), "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "FEASIBLE" in r.stdout
    doc = json.loads(out.read_text())
    v = subprocess.run([sys.executable, "-m", "hybrid", "validate", str(DOMAIN), str(PROBLEM), str(out)],
                       capture_output=True, text=True, timeout=300)
    assert v.returncode == 0, v.stdout + v.stderr
    doc["final_poses"][_placed(doc)[-1]][2] += 0.1
    out.write_text(json.dumps(doc))
    v = subprocess.run([sys.executable, "-m", "hybrid", "validate", str(DOMAIN), str(PROBLEM), str(out)],
                       capture_output=True, text=True, timeout=300)
    assert v.returncode == 1
    assert "floats" in v.stdout


def test_same_seed_same_plan():
    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    a = hybrid.plan(problem, search_options=["rollouts=30"], seed=3, levels="end")
    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    b = hybrid.plan(problem, search_options=["rollouts=30"], seed=3, levels="end")
    assert a.plan == b.plan
    assert abs(a.objective - b.objective) <= 1e-9


def test_rerun_recording_has_world_and_search(tmp_path):
    from hybrid.viz.rerun_log import read_back

    rrd = tmp_path / "t.rrd"
    cmd = [sys.executable, "-m", "hybrid", "plan", str(DOMAIN), str(PROBLEM), "--scene", str(SCENE),
           "--levels", "end", "--search-opt", "rollouts=20", "--rerun", str(rrd), "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ents = read_back(rrd)
    assert "static" in ents["/world/objects/c1/shape"]
    assert "search" in ents["/world/objects/c1"]
    assert "search" in ents["/search/score"]
    assert "static" in ents["/plan"]


def test_plain_pddl_through_api():
    problem = hybrid.load(ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl")
    sol = hybrid.plan(problem)
    assert sol.feasible and sol.plan
    res = validate(ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl", sol.to_json())
    assert res.valid, res.reasons


def test_bad_output_path_is_exit_2(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("user data")
    cmd = [sys.executable, "-m", "hybrid", "plan", str(DOMAIN), str(PROBLEM), "--scene", str(SCENE),
           "--json", str(blocker / "r.json")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "a-file" in r.stderr
    assert blocker.read_text() == "user data"


def test_missing_output_directory_is_created(tmp_path):
    from hybrid.io import check_writable

    p = check_writable(tmp_path / "new" / "dir" / "r.json")
    assert p.parent.is_dir()


def test_unknown_search_lists_available():
    cmd = [sys.executable, "-m", "hybrid", "plan", str(DOMAIN), str(PROBLEM), "--scene", str(SCENE),
           "--search", "nope"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "mcts" in r.stderr and "beam" in r.stderr and "Traceback" not in r.stderr


def test_png_of_final_configuration(tmp_path, report):
    from hybrid.viz.render import render_report
    from hybrid.world import load_scene

    out = render_report(report, load_scene(SCENE), tmp_path / "tower.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_blocksworld_with_scene_reaches_goal_with_a_valid_full_path():
    """Re-stacking: intermediate placements on the table, a symbolic goal, all levels."""
    d, p, s = (ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl",
               ROOT / "geometry/blocks-4.yaml")
    sol = hybrid.plan(hybrid.load(d, p, scene=s), seed=0)
    assert sol.feasible and sol.path is not None and sol.path.feasible
    res = validate(d, p, sol.to_json(), scene=s)
    assert res.valid, res.reasons


def test_bad_plugin_options_are_exit_2(capsys):
    from hybrid.cli import main

    base = ["plan", str(DOMAIN), str(PROBLEM), "--scene", str(SCENE)]
    for extra, needle in ((["--search-opt", "bogus=1"], "valid options"),
                          (["--search-opt", "rollouts=abc"], "expected an integer"),
                          (["--objective", "nope"], "unknown objective 'nope'; available: ")):
        assert main(base + extra) == 2
        err = capsys.readouterr().err
        assert needle in err
        if "objective" in needle:  # other tests may have registered more objectives
            assert "cup-height" in err and "tower" in err
