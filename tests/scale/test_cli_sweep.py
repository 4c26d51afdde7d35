"""`hybrid sweep` end to end (one worker, tiny instances) and its input errors."""

from __future__ import annotations

import json

from hybrid.cli import main


def _args(out, *extra):
    return ["sweep", "--instances", "tower:4", "--count", "2", "--strategies", "mcts",
            "--search-opt", "mcts:rollouts=4", "--seeds", "0-1", "--executor", "inline",
            "--out", str(out), "--quiet", *extra]


def test_sweep_writes_rows_and_summary_then_resumes(tmp_path, capsys):
    out = tmp_path / "rows.jsonl"
    assert main(_args(out, "--summary-json", str(tmp_path / "s.json"))) == 0
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(rows) == 4 and all(r["status"] == "ok" and r["objects"] == 4 for r in rows)
    assert {(r["instance"], r["seed"]) for r in rows} == {
        (f"tower-4-s{i}", s) for i in (0, 1) for s in (0, 1)}
    text = capsys.readouterr().out
    assert "score_med" in text and "4 run, 0 skipped" in text
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary[0]["runs"] == 4 and summary[0]["size"] == "0-4"
    assert main(_args(out, "--resume")) == 0
    assert "0 run, 4 skipped" in capsys.readouterr().out
    assert len(out.read_text().splitlines()) == 4


def test_sweep_input_errors(tmp_path, capsys):
    out = tmp_path / "rows.jsonl"
    assert main(["sweep", "--instances", "tower:oops", "--out", str(out), "--quiet"]) == 2
    assert main(["sweep", "--instances", "tower:4", "--strategies", "nope", "--out", str(out)]) == 2
    assert main(["sweep", "--instances", "tower:4", "--search-opt", "beam:width=2",
                 "--out", str(out)]) == 2  # beam is not among --strategies
    assert main(["sweep", "--instances", "tower:4", "--search-opt", "rollouts=zero",
                 "--out", str(out)]) == 2
    assert main(["sweep", "--instances", "tower:4", "--retry-failed", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "hybrid sweep: error:" in err and "Traceback" not in err
    assert not out.exists() or out.read_text() == ""
