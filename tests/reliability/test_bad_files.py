"""Files no user should have to think about: binary, huge, unreadable — one
clear message naming the file, exit 2, no traceback, no output left behind."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hybrid.cli import main

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-3.pddl"


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, err


def test_binary_problem_file(tmp_path, capsys):
    bad = tmp_path / "p.pddl"
    bad.write_bytes(b"(define (problem x)\n\x00\x01\x02 garbage")
    code, err = _run(capsys, "check", DOMAIN, bad)
    assert code == 2 and str(bad) in err and "binary" in err and "Traceback" not in err
    assert f"{bad}:2" in err


def test_fifty_megabyte_problem_is_refused_quickly(tmp_path, capsys):
    big = tmp_path / "huge.pddl"
    with open(big, "wb") as f:
        f.truncate(50 * 2**20)  # sparse: instant to create
    code, err = _run(capsys, "check", DOMAIN, big)
    assert code == 2 and "50.0 MiB" in err and str(big) in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads every file")
def test_unreadable_domain(tmp_path, capsys):
    d = tmp_path / "d.pddl"
    d.write_text(DOMAIN.read_text())
    d.chmod(0)
    code, err = _run(capsys, "check", d, PROBLEM)
    assert code == 2 and str(d) in err


def test_bad_input_leaves_no_report(tmp_path, capsys):
    bad = tmp_path / "p.pddl"
    bad.write_text("(define (problem x) (:domain tower) (:objects c1 - cylindr) (:init) (:goal (and)))")
    out = tmp_path / "report.json"
    code, err = _run(capsys, "plan", DOMAIN, bad, "--json", out)
    assert code == 2 and "cylindr" in err
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_existing_report_survives_bad_input(tmp_path, capsys):
    out = tmp_path / "report.json"
    out.write_text('{"keep": true}')
    code, _ = _run(capsys, "plan", DOMAIN, tmp_path / "missing.pddl", "--json", out)
    assert code == 2 and out.read_text() == '{"keep": true}'
