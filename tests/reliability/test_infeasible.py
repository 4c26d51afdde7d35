"""Infeasible and degenerate problems: a clear "no feasible plan within budget",
exit code 1, and the report still written with what was tried."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hybrid.cli import main

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
BW = ROOT / "pddl/blocksworld/domain.pddl"
TOWER = ROOT / "pddl/tower/domain.pddl"


def _plan(tmp_path, capsys, *args: str) -> tuple[int, dict, str]:
    out = tmp_path / "report.json"
    rc = main(["plan", *map(str, args), "--json", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert out.exists(), "the report is written even without a plan"
    return rc, json.loads(out.read_text()), text


@pytest.mark.parametrize("problem", ["bw-no-action.pddl", "bw-unreachable.pddl"])
def test_plain_pddl_without_a_plan(problem, tmp_path, capsys):
    rc, doc, text = _plan(tmp_path, capsys, BW, DATA / problem)
    assert rc == 1
    assert doc["feasible"] is False and doc["plan"] == []
    assert doc["stop_reason"] == "exhausted"
    assert "no feasible plan within budget (the search space is exhausted" in text
    if problem == "bw-unreachable.pddl":
        assert doc["search"]["expanded"] > 10  # it did search the reachable space
    else:
        assert doc["search"]["expanded"] == 0


def test_unreachable_goal_within_budget(tmp_path, capsys):
    rc, doc, text = _plan(tmp_path, capsys, BW, DATA / "bw-unreachable.pddl",
                          "--search-opt", "max_expansions=5")
    assert rc == 1 and doc["plan"] == [] and doc["feasible"] is False
    assert doc["stop_reason"] == "max-expansions"
    assert text.rstrip().endswith("no feasible plan within budget")


def test_tower_no_action_applicable(tmp_path, capsys):
    rc, doc, text = _plan(tmp_path, capsys, TOWER, DATA / "tower-no-action.pddl",
                          "--scene", DATA / "tower-no-action.yaml")
    assert rc == 1
    assert doc["plan"] == [] and doc["feasible"] is False and doc["objective"] is None
    assert doc["search"]["evaluated"] == 0
    assert "no feasible plan within budget" in text


def test_tower_nothing_can_be_stacked(tmp_path, capsys):
    rc, doc, text = _plan(tmp_path, capsys, TOWER, DATA / "tower-boards-only.pddl",
                          "--scene", DATA / "tower-boards-only.yaml")
    assert rc == 1
    assert doc["plan"] == [] and doc["feasible"] is False
    assert "achieves nothing" in doc["search"]["no_plan_reason"]
    assert doc["search"]["stop_reason"] == "exhausted"
    assert doc["tried"], "what was tried (the empty plan) is in the report"
    assert "no feasible plan within budget (the only plan found is the empty one" in text


def test_target_table_out_of_reach(tmp_path, capsys):
    rc, doc, text = _plan(tmp_path, capsys, TOWER, ROOT / "pddl/tower/tower-3.pddl",
                          "--scene", DATA / "tower-3-far.yaml", "--levels", "keyframes",
                          "--top-k", "1", "--search-opt", "rollouts=10")
    assert rc == 1 and doc["feasible"] is False
    assert doc["plan"], "the best skeleton is reported with its failure"
    assert doc["levels"]["end"]["feasible"] is True  # level 1 knows no robot
    assert doc["levels"]["keyframes"]["feasible"] is False
    assert doc["levels"]["keyframes"]["max_eq"] > 0.1  # metres short of the target table
    assert [t["pruned"] for t in doc["tried"]] == ["keyframes infeasible"]
    assert "INFEASIBLE" in text and "no feasible plan within budget" in text
