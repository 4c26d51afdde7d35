"""What a run shows of its motion: refined candidates and infeasible paths in the
recording, INFEASIBLE on the picture."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

import hybrid

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


def test_the_recording_shows_refined_candidates_and_an_infeasible_path(tmp_path):
    from hybrid.viz.rerun_log import RerunLogger, read_back

    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    events = []
    logger = RerunLogger(tmp_path / "a.rrd", task=problem.task)
    logger.log_scene(problem.scene)
    sol = hybrid.plan(problem, seed=0, observers=[logger, events.append])
    refined = [e for e in events if getattr(e, "kind", None) == "refined"]
    assert refined and refined[-1].outcome == "feasible" and refined[-1].index == len(sol.tried)
    bad = replace(sol, path=replace(sol.path, feasible=False, status="1 of 8 phases infeasible (test)"))
    logger.log_solution(bad, violations=[(12, "path step 12.40: robot link wrist and c1 interpenetrate")])
    logger.close()
    ents = read_back(tmp_path / "a.rrd")
    assert "search" in ents["/search/refined"]
    assert "path" in ents["/path/status"] and "path" in ents["/path/violations"]


class _FirstKeyframesFail:
    """A backend whose first keyframes come back infeasible: levels 2/3 then try a
    second candidate, and the recording must show both solves."""

    def __init__(self, inner):
        self.inner, self.calls = inner, 0
        self.name = inner.name

    def end_state(self, skeleton):
        return self.inner.end_state(skeleton)

    def keyframes(self, skeleton, end):
        self.calls += 1
        res = self.inner.keyframes(skeleton, end)
        return replace(res, feasible=False, status="failed for the test") if self.calls == 1 else res

    def path(self, skeleton, keyframes):
        return self.inner.path(skeleton, keyframes)

    def stats(self):
        return self.inner.stats()


def test_the_recording_names_its_run_shows_the_robot_everywhere_and_every_candidates_solve(tmp_path):
    from rerun.chunk import RrdReader

    from hybrid.viz.rerun_log import ObservedBackend, RerunLogger, read_back, run_ids

    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    app, rec = run_ids(PROBLEM, 0)
    assert app == "hybrid tower-6-s0" and rec.startswith("tower-6-s0-seed0-")
    assert run_ids(PROBLEM, 0)[1] != rec  # unique per run
    logger = RerunLogger(tmp_path / "a.rrd", application_id=app, recording_id=rec, task=problem.task)
    logger.log_scene(problem.scene)
    backend = ObservedBackend(_FirstKeyframesFail(problem.backend()), logger)
    sol = hybrid.plan(problem, seed=0, backend=backend, observers=[logger])
    assert len(sol.tried) >= 2 and sol.tried[0]["pruned"] == "keyframes infeasible"
    logger.log_solution(sol)
    logger.close()
    reader = RrdReader(str(tmp_path / "a.rrd"))
    (store,) = reader.recordings()
    assert (store.application_id, store.recording_id) == (app, rec)
    assert reader.blueprints(), "a default blueprint goes with the recording"
    ents = read_back(tmp_path / "a.rrd")
    for j in problem.scene.robot.joints:  # every link with shapes has geometry
        for k in range(len(j.shapes)):
            assert f"/world/robot/{j.name}/shape{k}/geom" in ents
        # and a transform on every timeline that shows the robot
        assert {"search", "keyframe", "path", "solver"} <= ents[f"/world/robot/{j.name}"], j.name
    assert "/world/robot/base/visual/geom" in ents  # the base has no shape: a visual disc
    for k in range(1, len(sol.tried) + 1):  # the solver traces of every candidate tried
        assert "solver" in ents[f"/solver/keyframes/candidate{k}/sos"]
    assert "solver" in ents[f"/solver/path/candidate{len(sol.tried)}/sos"]


def test_the_robot_starts_at_home_on_the_search_timeline():
    """The transforms logged at step 0 are the robot file's home pose by forward
    kinematics: the gripper above the table in front of the base, not at the origin."""
    from hybrid.viz.rerun_log import _home_poses

    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    home = _home_poses(problem.scene.robot)
    g = home["robot/gripper"]
    base = home["robot/base"]
    assert g[0] - base[0] > 0.3 and g[2] > 0.5  # in front of the base, above the table
    sol = hybrid.plan(problem, seed=0, levels="path", search_options=["rollouts=20"])
    first = sol.path.poses[0]  # the path starts at the start configuration: home
    for k, v in home.items():
        assert abs(first[k] - v).max() < 1e-9, k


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


def _blue(png: Path) -> int:
    import matplotlib.image as mpimg

    img = mpimg.imread(png)[..., :3]
    return int(((img[..., 2] > 0.8) & (img[..., 0] < 0.3) & (img[..., 1] > 0.3) & (img[..., 1] < 0.6)).sum())


def test_the_picture_shows_the_robot_its_path_and_the_whole_scene(tmp_path):
    from hybrid.viz.render import drawing, render_report
    from hybrid.world.kinematics import World

    problem = hybrid.load(DOMAIN, PROBLEM, scene=SCENE)
    sol = hybrid.plan(problem, seed=0, search_options=["rollouts=30"])
    doc = sol.to_json()
    assert doc["feasible"]
    q = doc["path"]["q"]
    d = drawing(problem.scene, doc["final_poses"], q[-1], q)
    # every object, the far side table included, inside the axes' box
    for name, o in problem.scene.objects.items():
        reach = np.linalg.norm(o.size) / 2 if o.shape == "box" else np.hypot(o.size[0], o.size[1] / 2)
        p = np.asarray(doc["final_poses"].get(name, o.position))[:3]
        assert np.all(p - reach <= d.hi + 1e-9) and np.all(p + reach >= d.lo - 1e-9), name
    # the robot at the final keyframe: its gripper pad where FK of the last row puts the gripper
    world = World.from_robot(problem.scene.robot, manipulation_frame=False)
    K = world.fk(np.asarray(q)[:, :world.n], jacobians=False)
    g = world.index[problem.scene.robot.gripper]
    assert d.robot_faces >= 6 * sum(len(j.shapes) for j in problem.scene.robot.joints)
    pad = np.concatenate(d.faces[-6:])  # the gripper is the robot file's last shape
    assert np.linalg.norm(pad.mean(0) - K.pos[-1, g]) < 0.06
    # the gripper's path, row by row
    np.testing.assert_allclose(d.gripper_path, K.pos[:, g])
    out = render_report(doc, problem.scene, tmp_path / "run.png")
    assert _blue(out) > 100  # the path's line is in the picture
    assert _red(out) < 50  # and no INFEASIBLE stamp on a feasible plan
