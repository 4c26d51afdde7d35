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


def test_every_registered_generator_sweeps(tmp_path, capsys):
    """``--instances NAME:N`` for each generator the registry knows (tower, blocksworld,
    cup): a tiny sweep plans each on its own bundled domain and objective."""
    from hybrid.plugins import instances

    names = instances().names()
    assert {"tower", "blocksworld", "cup"} <= set(names)
    for name in names:
        out = tmp_path / f"{name}.jsonl"
        assert main(["sweep", "--instances", f"{name}:2", "--count", "1", "--strategies", "mcts",
                     "--search-opt", "mcts:rollouts=3", "--seeds", "0", "--executor", "inline",
                     "--levels", "end", "--out", str(out), "--quiet"]) == 0, name
        (row,) = [json.loads(x) for x in out.read_text().splitlines()]
        assert row["status"] == "ok" and row["objects"] == 2 and row["source"] == name, row
        assert row["plan_length"] is not None, row


def test_unknown_generator_lists_the_registered_ones(tmp_path, capsys):
    out = tmp_path / "rows.jsonl"
    assert main(["sweep", "--instances", "towr:4", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "towr" in err and "tower" in err and "blocksworld" in err and "cup" in err
    assert main(["sweep", "--instances", "cup:3:blocks=2", "--out", str(out), "--quiet"]) == 2
    assert main(["sweep", "--instances", "blocksworld:3:blocks=0.5", "--out", str(out),
                 "--quiet"]) == 2  # blocksworld has no options
    assert "Traceback" not in capsys.readouterr().err
