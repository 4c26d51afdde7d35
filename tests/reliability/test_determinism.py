"""Same inputs + seed -> identical plan and objective (1e-9), in separate
processes with different PYTHONHASHSEED, with and without the rerun logger."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


def _cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "hybrid", "plan", str(DOMAIN), str(PROBLEM), "--scene", str(SCENE),
            "--search-opt", "rollouts=40", "--seed", "3", "--levels", "keyframes",
            "--json", str(out), "--quiet", *extra]


@pytest.fixture(scope="module")
def runs(tmp_path_factory, tower6_problem):
    """Run 0: a child process, PYTHONHASHSEED=4242, rerun logger on. Run 1: this
    process (another hash seed), no logger; both at once (two cores)."""
    import hybrid

    pytest.importorskip("rerun")
    tmp = tmp_path_factory.mktemp("det")
    seed = "4242" if os.environ.get("PYTHONHASHSEED") != "4242" else "77"
    out = tmp / "r0.json"
    p = subprocess.Popen(_cmd(out, "--rerun", str(tmp / "r0.rrd")), cwd=ROOT,
                         env=dict(os.environ, PYTHONHASHSEED=seed),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sol = hybrid.plan(tower6_problem, search_options=["rollouts=40"], seed=3, levels="keyframes")
    here = json.loads(json.dumps(sol.to_json()))
    _, err = p.communicate(timeout=300)
    assert p.returncode in (0, 1), err
    assert (tmp / "r0.rrd").stat().st_size > 0
    return json.loads(out.read_text()), here


def _max_pose_diff(a: dict, b: dict) -> float:
    assert set(a) == set(b)
    return max(float(np.abs(np.subtract(a[k], b[k])).max()) for k in a)


def test_same_plan_and_objective(runs):
    a, b = runs
    assert a["plan"] and a["plan"] == b["plan"]
    assert abs(a["objective"] - b["objective"]) <= 1e-9
    assert a["objective_terms"].keys() == b["objective_terms"].keys()
    for k in a["objective_terms"]:
        if "time" in k:  # diagnostics (warm_time_s): wall-clock, not part of the answer
            continue
        assert abs(a["objective_terms"][k] - b["objective_terms"][k]) <= 1e-9


def test_same_geometry_and_levels(runs):
    a, b = runs
    assert _max_pose_diff(a["final_poses"], b["final_poses"]) <= 1e-9
    assert a["feasible"] == b["feasible"]
    for lv in ("end", "keyframes"):
        ra, rb = a["levels"][lv], b["levels"][lv]
        assert ra["feasible"] == rb["feasible"]
        assert abs(ra["cost"] - rb["cost"]) <= 1e-9 * max(1.0, abs(ra["cost"]))
    qa, qb = np.array(a["keyframes"]["q"]), np.array(b["keyframes"]["q"])
    assert qa.shape == qb.shape and np.abs(qa - qb).max() <= 1e-9


def test_same_search_trace(runs):
    a, b = runs
    for key in ("evaluated", "expanded", "generated", "best_score", "plan_length", "stop_reason"):
        assert a["search"][key] == b["search"][key], key
    assert [t.get("score") for t in a["tried"]] == [t.get("score") for t in b["tried"]]
