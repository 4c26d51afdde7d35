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
    assert "solver" in ents["/solver/path/candidate1/sos"]
    assert "solver" in ents["/solver/keyframes/candidate1/max_eq"]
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


def test_read_recording_prints_the_candidates(tmp_path, capsys):
    """The example reads a small recording back (rerun.chunk.RrdReader) and lists every
    level-1 candidate and levels 2/3's verdicts, as the run's events had them."""
    import hybrid
    from hybrid.viz.rerun_log import ObservedBackend, RerunLogger, run_ids

    problem = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-3.pddl",
                          scene=ROOT / "geometry/tower-3.yaml")
    app, rec = run_ids("tower-3", 0)
    logger = RerunLogger(tmp_path / "t3.rrd", application_id=app, recording_id=rec, task=problem.task)
    logger.log_scene(problem.scene)
    events = []
    backend = ObservedBackend(problem.backend(), logger)
    sol = hybrid.plan(problem, seed=0, backend=backend,
                      observers=[logger, events.append])
    logger.log_solution(sol)
    logger.close()
    out = _load("read_recording").main([str(tmp_path / "t3.rrd")])
    printed = capsys.readouterr().out
    assert out["application_id"] == "hybrid tower-3" and out["recording_id"] == rec
    assert len(out["candidates"]) == sol.search["backend"]["end_state_calls"] > 3
    assert [s for s, _, _ in out["candidates"]] == list(range(1, len(out["candidates"]) + 1))
    refined = [e for e in events if getattr(e, "kind", None) == "refined"]
    assert len(out["refined"]) == len(refined) == len(sol.tried) >= 1
    assert out["refined"][-1][2].startswith(f"candidate {len(sol.tried)} ")
    assert sol.plan[0] in printed and "levels 2/3 tried" in printed
