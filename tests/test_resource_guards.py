"""The object cap (issue 19): a problem with more objects than the cap is refused
before the (superlinear) PDDL reader runs, with a message naming the cap and how
to raise it; the cap is an option and an environment variable."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from hybrid.cli import main
from hybrid.io import MAX_OBJECTS, count_pddl_objects

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "pddl/tower/domain.pddl"


def _problem(tmp_path, n: int) -> Path:
    objs = " ".join(f"c{i}" for i in range(n))
    init = " ".join(f"(on c{i} side)" for i in range(n))
    p = tmp_path / f"p{n}.pddl"
    p.write_text(f"(define (problem big) (:domain tower)\n  ; a comment (:objects x y z)\n"
                 f"  (:objects side target - table\n {objs} - cylinder)\n"
                 f"  (:init (handempty) (build-on target) {init}) (:goal (handempty)))\n")
    return p


def test_count_skips_types_and_comments():
    assert count_pddl_objects("(define (problem p) ; (:objects q)\n (:objects a b - t c - u)") == (3, 2)
    assert count_pddl_objects("(define (problem p) (:init))") == (0, 0)


def test_5000_objects_refused_before_parsing(tmp_path, capsys):
    p = _problem(tmp_path, 5000)  # ~100 KB; took 15 s (and 300 s / 11 GB with boards) before
    t0 = time.monotonic()
    assert main(["check", str(DOMAIN), str(p)]) == 2
    assert time.monotonic() - t0 < 10
    err = capsys.readouterr().err
    assert f"{p}:3" in err and "5002 objects" in err and str(MAX_OBJECTS) in err
    assert "--max-objects" in err and "HYBRID_MAX_OBJECTS" in err


def test_cap_by_option_and_environment(tmp_path, capsys, monkeypatch):
    p = _problem(tmp_path, 4)
    assert main(["check", str(DOMAIN), str(p), "--max-objects", "5"]) == 2
    assert "6 objects; more than 5" in capsys.readouterr().err
    monkeypatch.setenv("HYBRID_MAX_OBJECTS", "5")
    assert main(["check", str(DOMAIN), str(p)]) == 2
    assert main(["plan", str(DOMAIN), str(p), "--quiet"]) == 2
    assert main(["check", str(DOMAIN), str(p), "--max-objects", "6"]) == 0
    monkeypatch.setenv("HYBRID_MAX_OBJECTS", "lots")
    assert main(["check", str(DOMAIN), str(p)]) == 2
    assert "HYBRID_MAX_OBJECTS='lots'" in capsys.readouterr().err


def test_the_python_api_honours_the_cap(tmp_path, monkeypatch):
    import hybrid
    from hybrid.errors import InputError

    p = _problem(tmp_path, 4)
    with pytest.raises(InputError, match="6 objects; more than 5") as e:
        hybrid.load(DOMAIN, p, max_objects=5)
    assert e.value.line == 3
    monkeypatch.setenv("HYBRID_MAX_OBJECTS", "5")
    with pytest.raises(InputError, match="more than 5"):
        hybrid.load(DOMAIN, p)
    assert hybrid.load(DOMAIN, p, max_objects=6).task is not None


def test_sweep_units_honour_the_cap(tmp_path, monkeypatch):
    from hybrid.scale.executor import InlineExecutor
    from hybrid.scale.instances import parse_instances
    from hybrid.scale.sweep import SweepConfig, build_units, run_sweep

    monkeypatch.setenv("HYBRID_MAX_OBJECTS", "3")
    units = build_units(SweepConfig(instances=parse_instances(["tower:3"], 1, 0, None, None),
                                    strategies=["mcts"], seeds=[0]))
    res = run_sweep(units, InlineExecutor(), tmp_path / "rows.jsonl")
    assert res.failed == 1
    assert "HYBRID_MAX_OBJECTS" in res.rows[0]["error"]
