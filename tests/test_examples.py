"""Every example runs, with a small budget, and does what it says."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_tower_rerun(tmp_path):
    from hybrid.viz.rerun_log import read_back

    report = _load("tower_rerun").main(["--out", str(tmp_path), "--rollouts", "20"])
    assert report["feasible"] and report["levels"]["path"]["feasible"]
    ents = read_back(tmp_path / "tower.rrd")
    assert "path" in ents["/world/objects/c1"] and "keyframe" in ents["/world/objects/c1"]
    assert "search" in ents["/search/best"]
    assert "solver" in ents["/solver/path/sos"] and "solver" in ents["/solver/keyframes/max_eq"]
    assert "path" in ents["/world/robot/gripper"]  # the robot moves along the path
    assert any(e.startswith("/world/robot/") and e.endswith("/geom") for e in ents)


def test_custom_objective():
    sol = _load("custom_objective").main()
    # the 'wide' reward counts posts on the table: both cylinders of tower-6 end there
    assert sol.feasible
    assert sum(a.startswith("(place-post-on-table") for a in sol.plan) == 2
    assert 1.5 < sol.objective <= 2.0


def test_custom_search():
    sol = _load("custom_search").main()
    assert sol.search["strategy"] == "greedy"
    assert sol.feasible and sol.objective > 40  # a 4-level tower: r = 10 h + S >= 40


def test_blocksworld_api_and_up():
    plan, up_len = _load("blocksworld").main()
    assert plan and up_len == len(plan)
