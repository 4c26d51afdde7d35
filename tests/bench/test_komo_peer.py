"""`hybrid bench komo --peer robotic`: the skip path (always) and a real rai run (when installed).

rai runs the same tower shapes (tower_task) with a floating gripper; these tests check the
plumbing of its columns and that what rai reports as solved really is a built tower, read
back from rai's own frames, not just a number we copy.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from hybrid.bench import _komo_robotic as peer
from hybrid.bench import komo, parse_args
from hybrid.cli import main
from hybrid.errors import InputError

CONTRACT = ("objects", "level", "steps", "time_s", "max_eq", "max_ineq", "feasible")


@pytest.fixture
def no_robotic(monkeypatch):
    # a None entry makes `import robotic` raise ImportError, as on a machine without it
    monkeypatch.setitem(sys.modules, "robotic", None)


def test_missing_robotic_is_reported_with_the_reason(no_robotic):
    ry, why = peer.load_robotic()
    assert ry is None and "robotic" in why  # ModuleNotFoundError: ... robotic ...


def test_missing_robotic_skips_the_peer_and_keeps_the_table(no_robotic, capsys):
    rows = komo.run(parse_args(komo, objects=[1], repeats=1, levels=["keyframes"], peer="robotic"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "peer robotic skipped" in err[0]
    assert "apt-get install liblapack3" in err[0] and "pip install robotic" in err[0]
    (r,) = rows
    assert all(k in r for k in CONTRACT) and r["feasible"] is True
    assert all(r[k] is None for k in peer.PEER_KEYS)


def test_missing_robotic_cli_exits_0(no_robotic, capsys):
    rc = main(["bench", "komo", "--objects", "1", "--levels", "keyframes", "--repeats", "1",
               "--peer", "robotic"])
    out = capsys.readouterr()
    assert rc == 0
    assert "peer robotic skipped" in out.err and "Traceback" not in out.err
    assert "peer_time_s" in out.out and "keyframes" in out.out


def test_without_peer_option_the_peer_columns_are_none(capsys):
    (r,) = komo.run(parse_args(komo, objects=[1], repeats=1, levels=["keyframes"]))
    assert all(r[k] is None for k in peer.PEER_KEYS)
    assert capsys.readouterr().err == ""


def test_bad_peer_repeats_is_an_input_error():
    with pytest.raises(InputError):
        komo.run(parse_args(komo, objects=[1], peer="robotic", peer_repeats=0))


def test_a_rai_failure_costs_only_its_row():
    class Broken:
        def solve(self, *a, **kw):
            raise RuntimeError("frame.cpp:setJoint CHECK failed\nSTACK...")

    res, status = komo._solve_peer(Broken(), 1, 1, 1)
    assert res is None and status == "rai error: frame.cpp:setJoint CHECK failed"


def _run(seed, time_s, max_eq, feasible):
    return peer.PeerRun(seed=seed, time_s=time_s, cpu_s=time_s, evals=10 + seed, max_eq=max_eq,
                        max_ineq=0.0, sum_eq=2 * max_eq, sum_ineq=0.0, feasible=feasible)


def test_peer_columns_are_medians_and_majorities():
    runs = [_run(1, 0.5, 2e-3, True), _run(2, 0.9, 5e-4, True), _run(3, 0.4, 3.0, False)]
    z = np.zeros((1, 3))
    res = peer.PeerResult(runs=runs, dim=4, rows=5, placed=z, final=z, targets=z, waypoints=[])
    row = peer.peer_columns(2.0, res, "ok")
    assert row["peer_time_s"] == pytest.approx(0.5) and row["ratio"] == pytest.approx(4.0)
    assert row["peer_eq"] == pytest.approx(2e-3) and row["peer_sum_eq"] == pytest.approx(4e-3)
    assert row["peer_evals"] == 12
    assert row["peer_feasible"] is True and row["peer_ok"] == "2/3"  # rai's own flag, 2 of 3
    assert row["peer_strict"] is False  # only seed 2 meets max |eq| <= 1e-3
    assert [r["seed"] for r in row["peer_runs"]] == [1, 2, 3]


# ---------------------------------------------------------------- with robotic installed


@pytest.fixture(scope="module")
def ry():
    # importorskip, but through load_robotic: rai writes its log file into the cwd on import
    mod, why = peer.load_robotic()
    if mod is None:
        pytest.skip(f"robotic not importable: {why}")
    return mod


def test_peer_columns_are_filled(ry):
    rows = komo.run(parse_args(komo, objects=[1], repeats=1, peer="robotic"))
    assert [r["level"] for r in rows] == ["keyframes", "path"]
    for r in rows:
        assert r["peer_status"] == "ok"
        assert r["peer_time_s"] > 0 and r["peer_evals"] > 0
        assert r["ratio"] == pytest.approx(r["time_s"] / r["peer_time_s"])
        assert np.isfinite(r["peer_eq"]) and r["peer_eq"] >= 0 and r["peer_ineq"] >= 0
        assert r["peer_strict"] == (r["peer_eq"] <= 1e-3 and r["peer_ineq"] <= 1e-3)
        assert isinstance(r["peer_feasible"], bool)
    # same phases in both: the path adds only the floating gripper's 7 coordinates (position +
    # quaternion) per extra slice; each switch's 7 joint coordinates appear once in both
    assert rows[1]["peer_dim"] - rows[0]["peer_dim"] == 7 * (rows[1]["steps"] - rows[0]["steps"])


def test_rai_keyframes_build_the_tower(ry):
    """Read the cubes back from rai's solved keyframes and compare with the tower poses.

    Tolerance: the place rows are unscaled position differences (meters), so every cube's
    error must be within rai's own max |eq| at that solution (consistency of the read-back
    and of our violation measure), and within 5 mm absolutely: a 0.08 m cube displaced by
    less than 5 mm still overlaps the one below by over 90 %, i.e. it rests on it. (rai's
    default stop tolerance is 1e-2 on summed errors, so the strict 1e-3 is not promised.)
    """
    tower = peer.RaiTower(ry, 2)
    res = tower.solve(1, 1, 1)
    start = np.array([b.p for b in tower.bodies[2:]])
    assert np.all(np.linalg.norm(start - res.targets, axis=1) > 0.5)  # not satisfied by the start
    err = np.abs(res.placed - res.targets).max()
    assert err <= res.runs[0].max_eq + 1e-9
    assert err <= 5e-3
    # the stable switch keeps each cube where it was put: unchanged at the last slice
    np.testing.assert_allclose(res.final, res.placed, atol=1e-6)


def test_rai_runs_are_reproducible_by_seed(ry):
    # rai's solve is random; seeding run r with r makes the benchmark repeatable
    tower = peer.RaiTower(ry, 2)
    a, b = tower.solve(1, 1, 2), tower.solve(1, 1, 2)
    assert [(r.evals, r.max_eq) for r in a.runs] == [(r.evals, r.max_eq) for r in b.runs]
    assert [r.seed for r in a.runs] == [1, 2]


def test_robotic_is_imported_from_a_private_fresh_directory(tmp_path, monkeypatch):
    # issue 19: the import ran in a fixed /tmp/hybrid-robotic, where any local user
    # could plant a rai.cfg first
    import os
    import stat
    from pathlib import Path

    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "robotic.py").write_text("import os\nCWD = os.getcwd()\n")
    monkeypatch.syspath_prepend(str(fake))
    monkeypatch.delitem(sys.modules, "robotic", raising=False)
    before = os.getcwd()
    mod, why = peer.load_robotic()
    assert mod is not None, why
    assert os.getcwd() == before
    d = Path(mod.CWD)
    assert d.name.startswith("hybrid-robotic-") and d != Path("/tmp/hybrid-robotic")
    assert stat.S_IMODE(d.stat().st_mode) == 0o700
    monkeypatch.delitem(sys.modules, "robotic", raising=False)
    mod2, _ = peer.load_robotic()
    assert Path(mod2.CWD) != d  # fresh each time
