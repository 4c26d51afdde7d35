"""Sweep runner: streaming rows, resume after interruption, torn lines, summary."""

from __future__ import annotations

import json

import pytest

from hybrid.errors import InputError
from hybrid.scale.executor import InlineExecutor, LocalExecutor
from hybrid.scale.summary import size_bucket, summarize
from hybrid.scale.sweep import read_rows, run_sweep
from hybrid.scale.testing import FaultUnit


class Counting:
    """An executor proxy that records which units it was asked to run."""

    def __init__(self, inner):
        self.inner, self.seen = inner, []
        self.name, self.workers = inner.name, inner.workers

    def map_unordered(self, units):
        units = list(units)
        self.seen += [u.key for u in units]
        yield from self.inner.map_unordered(units)


def _units(n=6):
    return [FaultUnit(f"u{i}", "ok", i) for i in range(n)]


class _Stop(KeyboardInterrupt):
    pass


def _stop_after(k):
    count = {"n": 0}

    def on_row(_row):
        count["n"] += 1
        if count["n"] >= k:
            raise _Stop

    return on_row


def test_interrupted_sweep_keeps_rows_and_resume_runs_only_the_rest(tmp_path):
    out = tmp_path / "rows.jsonl"
    units = [FaultUnit(f"u{i}", "ok", i, delay=0.05) for i in range(6)]
    with pytest.raises(KeyboardInterrupt), LocalExecutor(2) as ex:
        run_sweep(units, ex, out, on_row=_stop_after(2))
    first = out.read_bytes()
    kept, _ = read_rows(out)
    assert len(kept) == 2 and all(r["status"] == "ok" for r in kept)
    ex2 = Counting(InlineExecutor())
    res = run_sweep(units, ex2, out, resume=True)
    assert res.skipped == 2 and res.computed == 4
    assert sorted(ex2.seen) == sorted(u.key for u in units if u.key not in {r["key"] for r in kept})
    assert out.read_bytes().startswith(first)  # finished rows untouched
    rows, _ = read_rows(out)
    assert sorted(r["key"] for r in rows) == sorted(u.key for u in units)
    assert {r["key"]: r["value"] for r in rows} == {u.key: 2 * u.value for u in units}
    again = Counting(InlineExecutor())
    res = run_sweep(units, again, out, resume=True)
    assert res.computed == 0 and again.seen == [] and len(res.rows) == 6


def test_torn_last_line_is_dropped_and_recomputed(tmp_path):
    out = tmp_path / "rows.jsonl"
    units = _units(3)
    run_sweep(units, InlineExecutor(), out)
    lines = out.read_text().splitlines(keepends=True)
    out.write_text(lines[0] + lines[1] + lines[2][: len(lines[2]) // 2])  # killed mid-write
    ex = Counting(InlineExecutor())
    res = run_sweep(units, ex, out, resume=True)
    assert ex.seen == [units[2].key] and res.skipped == 2
    text = out.read_text()
    assert text.startswith(lines[0] + lines[1]) and text.endswith("\n")
    assert [json.loads(x)["key"] for x in text.splitlines()] == [u.key for u in units]


def test_existing_rows_need_resume_or_overwrite(tmp_path):
    out = tmp_path / "rows.jsonl"
    run_sweep(_units(2), InlineExecutor(), out)
    with pytest.raises(InputError, match="--resume"):
        run_sweep(_units(2), InlineExecutor(), out)
    res = run_sweep(_units(3), InlineExecutor(), out, overwrite=True)
    assert res.computed == 3 and len(read_rows(out)[0]) == 3


def test_failed_rows_are_kept_unless_retry_failed(tmp_path):
    out = tmp_path / "rows.jsonl"
    units = [FaultUnit("good", "ok", 1), FaultUnit("bad", "raise", 2)]
    res = run_sweep(units, InlineExecutor(), out)
    assert res.failed == 1
    assert run_sweep(units, InlineExecutor(), out, resume=True).computed == 0
    ex = Counting(InlineExecutor())
    res = run_sweep(units, ex, out, resume=True, retry_failed=True)
    assert ex.seen == [units[1].key] and res.failed == 1 and len(res.rows) == 2


def test_summary_median_and_quartiles():
    rows = [{"strategy": "mcts", "objects": n, "status": "ok", "objective": float(v),
             "time_s": float(t), "feasible": True}
            for n, v, t in [(10, 1, 4), (11, 2, 3), (12, 3, 2), (14, 4, 1), (15, 9, 9)]]
    rows.append({"strategy": "mcts", "objects": 13, "status": "failed", "objective": None})
    table = summarize(rows, bucket=5)
    assert [(t["size"], t["runs"], t["failed"]) for t in table] == [("10-14", 5, 1), ("15-19", 1, 0)]
    t = table[0]
    assert t["score_med"] == 2.5 and t["score_q25"] == 1.75 and t["score_q75"] == 3.25
    assert t["time_med"] == 2.5 and t["feasible"] == 4
    assert size_bucket(29, 5) == "25-29" and size_bucket(None, 5) == "-" and size_bucket(7, 1) == "7"


def test_rows_agree_tolerates_last_bits_of_the_objective_only():
    from hybrid.scale.units import rows_agree

    a = {"key": "k", "status": "ok", "plan": ["(pick a b)"], "plan_length": 1,
         "objective": 95.16973502622982, "feasible": True, "evaluated": 5, "stop_reason": "x"}
    assert rows_agree(a, dict(a, objective=95.16973502622983, time_s=9.0))
    assert not rows_agree(a, dict(a, objective=95.1698))
    assert not rows_agree(a, dict(a, plan=["(pick b a)"]))
    assert not rows_agree(a, dict(a, evaluated=6))
