"""``hybrid bench motion --robot``: the same instance scenes with another robot, side by side."""

from __future__ import annotations

import yaml

from hybrid.bench.motion import _summary, robot_ratio, with_robot


def test_a_scene_gets_the_mobile_panda_and_default_keeps_the_scene(tmp_path):
    scene = tmp_path / "tower.yaml"
    scene.write_text("robot: default\nobjects:\n  side: {shape: box, size: [1, 1, 0.04], position: [0, 0, 0.58], "
                     "fixed: true}\n")
    assert with_robot(str(scene), "default", tmp_path) == str(scene)
    out = yaml.safe_load(open(with_robot(str(scene), "panda", tmp_path)))
    assert out["robot"]["urdf"] == "panda" and "planar-lift" in out["robot"]["base"]
    assert out["objects"]["side"]["size"] == [1, 1, 0.04]


def test_the_summary_is_per_robot_and_the_ratio_counts_validated_paths():
    rows = [{"robot": rb, "strategy": "mcts", "objects": 8, "validated": v, "time_to_path_s": 10.0 if v else None,
             "motion_s": 1.0, "objective": 50.0, "search_best": 50.0}
            for rb, v in [("default", True), ("default", True), ("panda", True), ("panda", False)]]
    s = _summary(rows)
    assert [(r["robot"], r["validated"], r["runs"]) for r in s if r["objects"] == "all"] == \
        [("default", 2, 2), ("panda", 1, 2)]
    assert robot_ratio(rows) == ["panda: 1 validated paths, default: 2 (50%)"]
