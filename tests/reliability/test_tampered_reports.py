"""A report tampered with is refused (exit 2, the field named) or invalid, never valid.

Each case starts from a real report of the bundled 6-object tower (all three
levels) and changes one thing."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import hybrid
from hybrid.errors import InputError
from hybrid.validation import validate

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


@pytest.fixture(scope="module")
def report() -> dict:
    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    doc = hybrid.plan(problem, seed=0).to_json()
    assert doc["feasible"]
    doc["inputs"]["scene"] = str(SCENE)
    assert validate(DOMAIN, PROBLEM, doc).valid
    return doc


def _first_object(doc):
    return min(doc["final_poses"])


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[path[-1]]
    else:
        d[path[-1]] = value


_DELETE = object()

REFUSED = {
    "pose as a string": lambda d: _set(d, ["final_poses", _first_object(d)], "0 0 0 1 0 0 0"),
    "final_poses as a list": lambda d: _set(d, ["final_poses"], list(d["final_poses"].values())),
    "pose as a dict": lambda d: _set(d, ["final_poses", _first_object(d)], {"x": 0}),
    "NaN in a path pose": lambda d: d["path"]["objects"]["moves"][0]["poses"].__setitem__(0, [math.nan] * 7),
    "a move past the path's end": lambda d: _set(d["path"]["objects"]["moves"][0], ["rows"],
                                                 [1, len(d["path"]["q"])]),
    "a move of an unlisted object": lambda d: _set(d["path"]["objects"]["moves"][0], ["object"], "ghost"),
    "fewer start poses than names": lambda d: d["path"]["objects"]["start"].pop(),
    "held shorter than q": lambda d: d["path"]["held"].pop(),
    "a joint name missing": lambda d: d["path"]["joint_names"].pop(),
    "time stamps decreasing": lambda d: _set(d["path"], ["t"], d["path"]["t"][::-1]),
    "schema 3": lambda d: _set(d, ["schema"], 3),
    "NaN in max_eq": lambda d: _set(d, ["levels", "path", "max_eq"], math.nan),
    "path deleted": lambda d: _set(d, ["path"], _DELETE),
    "path null": lambda d: _set(d, ["path"], None),
    "path empty": lambda d: _set(d, ["path"], {**d["path"], "q": [], "held": [], "t": None, "qd": None,
                                               "qdd": None, "phase_steps": []}),
    "levels deleted": lambda d: _set(d, ["levels"], _DELETE),
    "feasible deleted": lambda d: _set(d, ["feasible"], _DELETE),
    "schema deleted": lambda d: _set(d, ["schema"], _DELETE),
    "objective deleted": lambda d: _set(d, ["objective"], _DELETE),
    "keyframes deleted": lambda d: _set(d, ["keyframes"], _DELETE),
    "unknown object": lambda d: _set(d, ["final_poses", "ghost"], [0, 0, 1, 1, 0, 0, 0]),
    "path infeasible, report feasible": lambda d: _set(d, ["levels", "path", "feasible"], False),
    "a bool for a number": lambda d: _set(d, ["levels", "path", "cost"], True),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_tampered_report_is_refused_with_the_field(report, case):
    doc = copy.deepcopy(report)
    REFUSED[case](doc)
    with pytest.raises(InputError) as exc:
        validate(DOMAIN, PROBLEM, doc)
    assert str(exc.value)


def test_without_inputs_the_geometry_is_not_skipped(report):
    doc = copy.deepcopy(report)
    del doc["inputs"]
    a, b = sorted(doc["final_poses"])[:2]
    doc["final_poses"][a] = list(doc["final_poses"][b])  # one object driven into another
    with pytest.raises(InputError, match="names no scene"):
        validate(DOMAIN, PROBLEM, doc)
    res = validate(DOMAIN, PROBLEM, doc, scene=SCENE)
    assert not res.valid and any("interpenetrate" in r for r in res.reasons)


def test_an_empty_plan_with_a_built_towers_poses_is_invalid(report):
    doc = copy.deepcopy(report)
    doc["plan"] = []
    for lv in ("keyframes", "path"):
        doc[lv] = None
        doc["levels"][lv] = None
    doc["levels_run"] = ["end"]
    res = validate(DOMAIN, PROBLEM, doc)
    assert not res.valid and any("no action of the plan moves it" in r for r in res.reasons)


def test_a_resting_object_that_jumps_for_one_slice_is_invalid(report):
    doc = copy.deepcopy(report)
    held = doc["path"]["held"]
    t = next(i for i in range(1, len(held) - 1) if held[i] is None and held[i - 1] is None and held[i + 1] is None)
    name = next(n for n in sorted(doc["final_poses"]) if n not in {h for h in held if h})
    objs = doc["path"]["objects"]
    p = list(objs["start"][objs["names"].index(name)])
    p[0] += 0.5
    # one row away, the next row back where it stood
    objs["moves"] += [{"object": name, "rows": [t, t + 1], "poses": [p, objs["start"][objs["names"].index(name)]]}]
    objs["moves"].sort(key=lambda m: m["rows"][0])
    res = validate(DOMAIN, PROBLEM, doc)
    assert not res.valid and any(f"{name} moves 500.0 mm while not held" in r for r in res.reasons), res.reasons


def test_detail_poses_that_disagree_with_the_moves_are_refused(report):
    """``--report-detail`` poses are a second copy of the objects' poses: a tampered
    copy must not pass because the validator reads the other one."""
    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    doc = hybrid.plan(problem, seed=0, levels="path").to_json(detail=True)
    doc["inputs"]["scene"] = str(SCENE)
    assert validate(DOMAIN, PROBLEM, doc).valid
    name = doc["path"]["held"][next(i for i, h in enumerate(doc["path"]["held"]) if h)]
    doc["path"]["poses"][-1][name][2] += 0.3
    with pytest.raises(InputError, match="path.poses"):
        validate(DOMAIN, PROBLEM, doc)


def test_the_cli_exits_2_on_a_tampered_report(report, tmp_path):
    doc = copy.deepcopy(report)
    doc["final_poses"][_first_object(doc)] = "not a pose"
    f = tmp_path / "r.json"
    f.write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "hybrid", "validate", str(DOMAIN), str(PROBLEM), str(f)],
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "final_poses" in r.stderr and "Traceback" not in r.stderr
