"""The CLI skeleton: help, version, and the exit code for bad input."""

import subprocess
import sys
from pathlib import Path

from hybrid.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_help_lists_commands(capsys):
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    assert "bench" in out


def test_no_command_is_usage_error():
    assert main([]) == 2


def test_unknown_benchmark_is_exit_2():
    r = subprocess.run([sys.executable, "-m", "hybrid", "bench", "no-such-bench"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr


def test_the_summary_of_plain_pddl_gives_length_and_cost(capsys):
    assert main(["plan", str(ROOT / "pddl/blocksworld/domain.pddl"),
                 str(ROOT / "pddl/blocksworld/blocks-4.pddl"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "  8. " in out and "plan length 8, cost 8" in out
    assert "objective" not in out and "reward" not in out


def test_the_summary_of_a_geometric_run_names_the_objective_and_why_search_stopped(capsys):
    import re

    from hybrid.cli.plan import summary

    assert main(["plan", str(ROOT / "pddl/tower/domain.pddl"), str(ROOT / "pddl/tower/tower-6-s0.pddl"),
                 "--scene", str(ROOT / "geometry/tower-6-s0.yaml"), "--levels", "end", "--quiet"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"objective tower: (\S+) = reward (\S+) - f (\S+) - action cost (\S+)", out)
    assert m, out
    value, r, f, ac = map(float, m.groups())
    assert abs(r - f - ac - value) < 1e-3
    assert "terms: center" in out
    assert "stopped: iterations: the default 100 rollouts without a time limit" in out
    doc = {"plan": [], "objective": None, "levels": {}, "time_s": 1.0, "feasible": False,
           "inputs": {"patience": 10.0, "scene": "s.yaml"},
           "search": {"strategy": "mcts", "stop_reason": "stagnated", "options": {}}}
    assert "stagnated: no better end state for 10 s (--patience S" in summary(doc)
