"""The compact report (schema 2): lossless, small, and read by `hybrid validate`
together with schema 1 (a fixture written by hybrid before the change)."""

from __future__ import annotations

import copy
import gzip
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import hybrid
from hybrid.io import atomic_write_json
from hybrid.lgp.backend import EndStateResult, PathResult
from hybrid.report import Solution, object_tracks
from hybrid.validation import validate
from hybrid.validation_schema import check_report, expand_objects, path_poses

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
SIX = ROOT / "pddl/tower/tower-6-s0.pddl"
SIX_SCENE = ROOT / "geometry/tower-6-s0.yaml"
THREE = ROOT / "pddl/tower/tower-3.pddl"
THREE_SCENE = ROOT / "geometry/tower-3.yaml"
V1 = ROOT / "tests/data/report-v1-tower-3.json.gz"  # written by hybrid 2b8c64b (schema 1)


@pytest.fixture(scope="module")
def solved():
    problem = hybrid.load(DOMAIN, SIX, scene=SIX_SCENE)
    sol = hybrid.plan(problem, seed=0)
    assert sol.feasible
    return sol


def test_the_objects_encoding_is_lossless(solved):
    for level in ("path", "keyframes"):
        doc = solved.to_json()
        doc["inputs"]["scene"] = str(SIX_SCENE)
        rep = check_report(doc)
        got = path_poses(rep, level)
        want = getattr(solved, level).poses
        assert len(got) == len(want)
        for g, w in zip(got, want):
            objects = [k for k in w if not k.startswith("robot/")]
            assert sorted(g) == sorted(objects)
            for k in objects:
                np.testing.assert_array_equal(g[k], np.asarray(w[k], float))


def test_only_the_moving_objects_are_listed(solved):
    doc = solved.to_json()
    moves = doc["path"]["objects"]["moves"]
    held = doc["path"]["held"]
    # every move is of an object that is held at some row of it, or placed right after
    for m in moves:
        a, b = m["rows"]
        assert m["object"] in held[max(0, a - 1):b + 1], m["rows"]
    moved_rows = sum(m["rows"][1] - m["rows"][0] + 1 for m in moves)
    assert moved_rows < 0.3 * len(held) * len(doc["path"]["objects"]["names"])
    assert "poses" not in doc["path"] and "poses" not in doc["keyframes"]
    assert len(doc["path"]["joint_names"]) == len(doc["path"]["q"][0])


def test_time_stamps_come_from_the_path_and_may_be_absent(solved):
    doc = solved.to_json()
    doc["inputs"]["scene"] = str(SIX_SCENE)
    p = doc["path"]
    assert p["t"] is not None and len(p["t"]) == len(p["q"]) and p["t"][0] == 0.0
    assert np.all(np.diff(p["t"]) >= 0)
    assert np.asarray(p["qd"]).shape == (len(p["q"]), len(p["robot_dofs"]))
    assert validate(DOMAIN, SIX, doc).valid
    untimed = replace(solved, path=replace(solved.path, times=None, velocities=None, accelerations=None))
    doc = untimed.to_json()
    doc["inputs"]["scene"] = str(SIX_SCENE)
    assert doc["path"]["t"] is None and doc["path"]["qd"] is None
    assert validate(DOMAIN, SIX, doc).valid


def test_detail_adds_the_per_slice_poses(solved):
    doc = solved.to_json(detail=True)
    doc["inputs"]["scene"] = str(SIX_SCENE)
    assert len(doc["path"]["poses"]) == len(doc["path"]["q"])
    assert "robot/gripper" in doc["path"]["poses"][0]
    res = validate(DOMAIN, SIX, doc)
    assert res.valid and res.checks["path"]["link_pose_error_m"] < 1e-9


def _expand_reference(o, T):
    """The decoding spelled out row by row (the vectorized one is checked against it)."""
    cur = {n: list(p) for n, p in zip(o["names"], o["start"])}
    rows = []
    moves = sorted(o["moves"], key=lambda m: m["rows"][0])
    for t in range(T):
        for m in moves:
            a, b = m["rows"]
            if a <= t <= b:
                cur[m["object"]] = m["poses"][t - a]
        rows.append(dict(cur))
    return rows


def test_expansion_matches_a_row_by_row_reference():
    rng = np.random.default_rng(0)
    T, names = 30, ["a", "b", "c"]
    P = np.repeat(rng.normal(size=(1, 3, 7)), T, axis=0)
    P[5:9, 0] = rng.normal(size=(4, 7))   # a moves, then rests where it ended
    P[12:20, 1] = rng.normal(size=(8, 7))
    P[20:25, 0] = rng.normal(size=(5, 7))  # a again
    slices = [{n: P[t, i] for i, n in enumerate(names)} for t in range(T)]
    o = object_tracks(slices)
    assert [m["object"] for m in o["moves"]] == ["a", "b", "a"]

    class _O:
        pass

    oo = _O()
    oo.names, oo.start = o["names"], o["start"]
    oo.moves = [type("M", (), {"object": m["object"], "rows": m["rows"], "poses": m["poses"]})
                for m in o["moves"]]
    got_names, got = expand_objects(oo, T)
    ref = _expand_reference(o, T)
    for t in range(T):
        for i, n in enumerate(got_names):
            np.testing.assert_array_equal(got[t, i], ref[t][n])
            np.testing.assert_array_equal(got[t, i], P[t, i])


def _synthetic_tower(n_objects: int = 20, frames: int = 6) -> Solution:
    """A full report's motion at the size of a 20-object tower: every object carried
    once, 2 x 20 phases of 20 slices, 13 columns of q, timed."""
    rng = np.random.default_rng(1)
    names = [f"o{i}" for i in range(n_objects)] + ["side", "target"]
    T = 2 * n_objects * 20 + 1
    P = np.repeat(rng.normal(size=(1, len(names), 7)), T, axis=0)
    held: list[str | None] = [None] * T
    for i in range(n_objects):
        a = 40 * i + 21  # the carry phase of manipulation i
        P[a:a + 20, i] = rng.normal(size=(20, 7))
        P[a + 20:, i] = P[a + 19, i]
        held[a:a + 20] = [names[i]] * 20
    link = rng.normal(size=(T, frames, 7))
    slices = [{**{n: P[t, j] for j, n in enumerate(names)},
               **{f"robot/l{k}": link[t, k] for k in range(frames)}} for t in range(T)]
    path = PathResult(feasible=True, cost=0.0, q=rng.normal(size=(T, 13)), steps_per_phase=20,
                      poses=slices, held=held, phase_steps=[20] * (2 * n_objects),
                      dof_names=[f"j{i}" for i in range(13)], robot_dofs=list(range(7)),
                      times=np.cumsum(rng.random(T)) - 0.0, velocities=rng.normal(size=(T, 7)),
                      accelerations=rng.normal(size=(T, 7)))
    path.times[0] = 0.0
    end = EndStateResult(feasible=True, cost=0.0, score=1.0, poses={n: P[-1, j] for j, n in enumerate(names)})
    return Solution(plan=["(a)"] * (2 * n_objects), skeleton=[0] * (2 * n_objects),
                    levels_run=("end", "path"), end=end, path=path)


def test_a_20_object_towers_full_report_stays_under_2_mb(tmp_path):
    sol = _synthetic_tower()
    small = atomic_write_json(tmp_path / "r.json", sol.to_json()).stat().st_size
    big = atomic_write_json(tmp_path / "d.json", sol.to_json(detail=True)).stat().st_size
    assert small < 2_000_000, small
    assert big > 4 * small  # the per-slice poses are what made reports large
    rep = check_report(json.loads((tmp_path / "r.json").read_text()))
    assert len(path_poses(rep)) == len(sol.path.q)


def _v1(tmp_path) -> Path:
    f = tmp_path / "v1.json"
    f.write_bytes(gzip.decompress(V1.read_bytes()))
    return f


def test_a_schema_1_report_still_validates(tmp_path):
    f = _v1(tmp_path)
    doc = json.loads(f.read_text())
    assert doc["schema"] == 1 and "poses" in doc["path"] and "objects" not in doc["path"]
    r = subprocess.run([sys.executable, "-m", "hybrid", "validate", str(DOMAIN), str(THREE), str(f),
                        "--scene", str(THREE_SCENE)], capture_output=True, text=True, timeout=300,
                       check=False, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "valid: plan of 6 actions" in r.stdout
    # the verdict says the path was checked too, and how densely
    assert "path of " in r.stdout and "(every robot link and object)" in r.stdout


def test_a_tampered_schema_1_report_is_still_caught(tmp_path):
    doc = json.loads(_v1(tmp_path).read_text())
    bad = copy.deepcopy(doc)
    held = bad["path"]["held"]
    t = next(i for i in range(1, len(held) - 1) if held[i] is None and held[i - 1] is None)
    resting = next(n for n in sorted(bad["final_poses"]) if n not in set(held))
    bad["path"]["poses"][t][resting][0] += 0.5
    res = validate(DOMAIN, THREE, bad, scene=THREE_SCENE)
    assert not res.valid and any(f"{resting} moves" in r for r in res.reasons), res.reasons


def test_the_cli_writes_schema_2_and_detail_on_request(tmp_path):
    from hybrid.cli import main

    args = ["plan", str(DOMAIN), str(THREE), "--scene", str(THREE_SCENE), "--quiet"]
    assert main([*args, "--json", str(tmp_path / "a.json")]) == 0
    assert main([*args, "--json", str(tmp_path / "b.json"), "--report-detail"]) == 0
    a = json.loads((tmp_path / "a.json").read_text())
    b = json.loads((tmp_path / "b.json").read_text())
    assert a["schema"] == b["schema"] == 2
    assert "poses" not in a["path"] and len(b["path"]["poses"]) == len(b["path"]["q"])
    for f in ("a.json", "b.json"):
        assert validate(DOMAIN, THREE, tmp_path / f).valid
