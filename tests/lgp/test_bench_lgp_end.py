"""`hybrid bench lgp-end` on a tiny configuration: rows, columns, sanity."""

from __future__ import annotations

import numpy as np

from hybrid.bench import lgp_end, parse_args


def test_bench_rows_and_rollouts():
    args = parse_args(lgp_end, ["--objects", "6", "--end-states", "2", "--instances", "1"])
    rows = lgp_end.run(args)
    assert [r["warm_start"] for r in rows] == ["qp", "naive", "random"]
    for r in rows:
        assert set(lgp_end.COLUMNS) <= set(r)
        assert r["objects"] == 6 and r["end_states"] == 2
        assert 0.0 <= r["feasible_frac"] <= 1.0
        assert r["median_time_s"] > 0 or np.isnan(r["median_time_s"])


def test_full_rollout_places_every_piece_it_can():
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        task, geo = lgp_end.instance(8, 1, Path(tmp), Path(lgp_end.__file__).resolve().parents[2]
                                     / "pddl" / "tower" / "domain.pddl")
        rng = np.random.default_rng(0)
        plan = lgp_end.full_rollout(task, rng, 20, geo)
        s = task.init
        for a in plan:
            assert task.is_applicable(s, a)
            s = task.successor(s, a)
        ks = task.kinematics(s)
        assert ks.held is None and len(task.applicable(s)) == 0 or len(plan) == 20
        # no board on posts of unequal height
        from hybrid.lgp.level1.space import build_space

        assert build_space(ks, geo).mismatch == []


def test_sizes_in_one_of_the_issues_bins_are_pooled():
    rows = lgp_end.run(parse_args(lgp_end, ["--objects", "10", "11", "4", "--end-states", "1",
                                            "--instances", "1", "--starts", "naive"]))
    assert [r["objects"] for r in rows] == [10, 11, 4, "10-30"]  # 4 is in no bin
    a, b, _, pool = rows
    assert pool["end_states"] == 2 and pool["median_placed"] == np.median([a["median_placed"], b["median_placed"]])
    # one end state per size: the pooled median is the mean of the two
    assert pool["median_time_s"] == np.mean([a["median_time_s"], b["median_time_s"]])
    assert pool["feasible_frac"] == np.mean([a["feasible_frac"], b["feasible_frac"]])


def test_repeats_time_the_same_solves_by_the_fastest():
    import pytest

    from hybrid.errors import InputError

    argv = ["--objects", "6", "--end-states", "2", "--instances", "1", "--starts", "naive", "random"]
    one = lgp_end.run(parse_args(lgp_end, argv))
    three = lgp_end.run(parse_args(lgp_end, [*argv, "--repeats", "3"]))
    for a, b in zip(one, three):  # the same solves: only the times differ
        assert {k: v for k, v in a.items() if "time" not in k} == {k: v for k, v in b.items() if "time" not in k}
    with pytest.raises(InputError, match="--repeats"):
        lgp_end.run(parse_args(lgp_end, [*argv, "--repeats", "0"]))
