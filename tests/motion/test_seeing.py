"""What a run shows of its motion: refined candidates and infeasible paths in the
recording, INFEASIBLE on the picture."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import hybrid
from hybrid.cli.plan import _named

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


def test_the_recording_shows_refined_candidates_and_an_infeasible_path(tmp_path):
    from hybrid.viz.rerun_log import RerunLogger, read_back

    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    events = []
    logger = RerunLogger(tmp_path / "a.rrd")
    logger.log_scene(problem.scene)
    sol = hybrid.plan(problem, seed=0, observers=[_named(logger, problem.task), events.append])
    refined = [e for e in events if getattr(e, "kind", None) == "refined"]
    assert refined and refined[-1].outcome == "feasible" and refined[-1].index == len(sol.tried)
    bad = replace(sol, path=replace(sol.path, feasible=False, status="1 of 8 phases infeasible (test)"))
    logger.log_solution(bad, violations=[(12, "path step 12.40: robot link wrist and c1 interpenetrate")])
    logger.close()
    ents = read_back(tmp_path / "a.rrd")
    assert "search" in ents["/search/refined"]
    assert "path" in ents["/path/status"] and "path" in ents["/path/violations"]


def _red(png: Path) -> int:
    import matplotlib.image as mpimg

    img = mpimg.imread(png)[..., :3]
    return int(((img[..., 0] > 0.8) & (img[..., 1] < 0.35) & (img[..., 2] < 0.35)).sum())


def test_the_picture_says_infeasible_when_the_plan_is(tmp_path):
    from hybrid.viz.render import render_report

    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    doc = hybrid.plan(problem, seed=0, levels="end").to_json()
    assert doc["feasible"]
    render_report(doc, problem.scene, tmp_path / "ok.png")
    doc["feasible"] = False
    doc["levels"]["end"]["feasible"] = False
    render_report(doc, problem.scene, tmp_path / "bad.png")
    assert _red(tmp_path / "bad.png") > 20 * max(1, _red(tmp_path / "ok.png"))
