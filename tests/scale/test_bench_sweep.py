"""`hybrid bench sweep` runs and checks its own rows (in-process executor: cheap)."""

from __future__ import annotations

from hybrid.bench import load, parse_args


def test_bench_sweep_rows():
    mod = load("sweep")
    args = parse_args(mod, ["--instances", "tower:4", "--count", "1", "--rollouts", "2",
                            "--workers", "1", "--executors", "inline"])
    rows = mod.run(args)
    assert len(rows) == 1
    r = rows[0]
    assert set(mod.COLUMNS) <= set(r)
    assert r["units"] == 1 and r["failed"] == 0 and r["diff_rows"] == 0
    assert r["per_min"] > 0 and r["speedup"] == 1.0
