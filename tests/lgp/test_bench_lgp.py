"""`hybrid bench lgp`'s paper part on a tiny budget: both psi variants per instance."""

from __future__ import annotations

import math

from hybrid.bench import lgp, parse_args


def test_paper_part_runs_each_instance_with_our_psi_and_the_papers():
    rows = lgp.run(parse_args(lgp, ["--parts", "paper", "--paper-instances", "1", "--rollouts", "4"]))
    assert [r["detail"].split(":")[0] for r in rows] == ["psi ours", "psi paper's"]
    assert len({r["instance"] for r in rows}) == 1 and 10 <= rows[0]["objects"] <= 29
    for r in rows:
        assert r["part"] == "paper" and r["strategy"] == "mcts"
        assert r["end_states"] >= 1 and r["level1_mean_s"] > 0.0
        assert r["score"] is None or math.isfinite(r["score"])
    assert "4 rollouts" in rows[0]["detail"] and "plan of" in rows[1]["detail"]
