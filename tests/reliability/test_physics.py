"""Physical validation with MuJoCo (hybrid.physics, `hybrid validate --physics`).

Known answers: a board on two posts stands, a board balanced on one post by its
edge falls, an object in mid-air falls; the planned tower-6 stands. Skipped
when MuJoCo is not installed (it is an optional extra)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

import hybrid
from hybrid.physics import DRIFT_TOL, build_mjcf, simulate
from hybrid.validation import check_configuration
from hybrid.world import load_scene

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
Q = [1.0, 0.0, 0.0, 0.0]
TOP = 0.6  # target table top


@pytest.fixture(scope="module")
def scene():
    return load_scene(DATA / "posts.yaml")


def _two_posts(board_x: float = 0.6) -> dict:
    return {"c1": [0.45, 0.0, TOP + 0.1, *Q], "c2": [0.75, 0.0, TOP + 0.1, *Q],
            "b1": [board_x, 0.0, TOP + 0.21, *Q]}


@pytest.mark.parametrize("contacts", ["stiff", "soft"])
def test_board_on_two_posts_stands(scene, contacts):
    rep = simulate(scene, _two_posts(), contacts=contacts)
    assert rep.stands, rep.reasons()
    assert rep.max_drift_m < 2e-3
    assert set(rep.objects) == {"c1", "c2", "b1", "k1"}  # fixed tables are not bodies
    assert all(o.tilt_deg < 1.0 for o in rep.objects.values())
    # our static check agrees
    assert not check_configuration(scene, _two_posts())[0]


@pytest.mark.parametrize("contacts", ["stiff", "soft"])
def test_board_overhanging_one_post_falls(scene, contacts):
    # the board's left end rests on c1 only: its centre of mass is 0.2 m beyond the post
    poses = {"c1": [0.5, 0.0, TOP + 0.1, *Q], "b1": [0.72, 0.0, TOP + 0.21, *Q]}
    rep = simulate(scene, poses, contacts=contacts)
    assert not rep.stands
    assert "b1" in rep.failed
    assert rep.objects["b1"].drift_m > 5 * DRIFT_TOL
    assert rep.objects["b1"].tilt_deg > 10
    assert any("b1 does not stand" in r for r in rep.reasons())
    assert check_configuration(scene, poses)[0]  # the static check also rejects it


def test_floating_object_falls(scene):
    rep = simulate(scene, {"k1": [0.6, 0.2, TOP + 0.3, *Q]})
    assert rep.failed == ["k1"]
    # free fall for 0.26 m, then it lies on the table
    assert rep.objects["k1"].final_drift_m == pytest.approx(0.26, abs=0.01)


def test_untouched_scene_stands_and_is_deterministic(scene):
    a = simulate(scene, {}, duration=0.5)
    b = simulate(scene, {}, duration=0.5)
    assert a.stands
    assert a.to_json() == b.to_json()


def test_mjcf_has_static_tables_and_free_pieces(scene):
    xml = build_mjcf(scene, {})
    assert xml.count("<freejoint") == 4
    assert 'name="target" type="box" size="0.5 0.5 0.02"' in xml


def test_bad_duration_or_contacts_is_input_error(scene):
    from hybrid.errors import InputError

    with pytest.raises(InputError):
        simulate(scene, {}, duration=0.0)
    with pytest.raises(InputError, match="contact model"):
        simulate(scene, {}, contacts="rubber")


@pytest.fixture(scope="module")
def tower6(tmp_path_factory):
    dom, prob = ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-6-s0.pddl"
    sc = ROOT / "geometry/tower-6-s0.yaml"
    problem = hybrid.load(dom, prob, scene=sc)
    sol = hybrid.plan(problem, search="mcts", search_options=["rollouts=30"], seed=0, levels="end")
    assert sol.feasible
    out = tmp_path_factory.mktemp("phys") / "r.json"
    out.write_text(json.dumps(sol.to_json()))
    return dom, prob, sc, out


def test_planned_tower6_stands(tower6):
    _, _, sc, out = tower6
    doc = json.loads(out.read_text())
    placed = [a.split()[1] for a in doc["plan"] if a.startswith("(place")]
    assert placed, "the plan builds something"
    rep = simulate(load_scene(sc), doc["final_poses"])
    assert rep.stands, rep.reasons()


def test_cli_validate_physics(tower6, tmp_path, capsys):
    from hybrid.cli import main

    dom, prob, sc, out = tower6
    res = tmp_path / "v.json"
    rc = main(["validate", str(dom), str(prob), str(out), "--scene", str(sc), "--physics",
               "--json", str(res)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "physics" in text and "max drift" in text
    doc = json.loads(res.read_text())
    assert doc["checks"]["physics"]["stands"] is True
    # lift the top piece 5 cm: the validator now fails and names it
    bad = json.loads(out.read_text())
    top = [a.split()[1] for a in bad["plan"] if a.startswith("(place")][-1]
    bad["final_poses"][top][2] += 0.05
    out2 = tmp_path / "bad.json"
    out2.write_text(json.dumps(bad))
    rc = main(["validate", str(dom), str(prob), str(out2), "--scene", str(sc), "--physics",
               "--physics-time", "1"])
    text = capsys.readouterr().out
    assert rc == 1
    assert f"physics: {top} does not stand" in text
    # bad --physics-time: exit 2 with a message, not a traceback
    assert main(["validate", str(dom), str(prob), str(out), "--scene", str(sc), "--physics",
                 "--physics-time", "-1"]) == 2
    assert "physics duration" in capsys.readouterr().err


def test_bench_physics_rows():
    from hybrid.bench import parse_args
    from hybrid.bench import physics as bench

    rows = bench.run(parse_args(bench, ["--instances", "1", "--objects", "4", "--rollouts", "10",
                                        "--duration", "0.5"]))
    assert len(rows) == 2
    r, total = rows
    assert set(bench.COLUMNS) >= set(r) - {"instance"}
    assert r["objects"] == 4 and isinstance(r["physics_stands"], bool)
    assert total["physics_stands"] == float(r["physics_stands"])
    assert total["static_check"] == float(r["static_check"])
