"""The CLI skeleton: help, version, and the exit code for bad input."""

import subprocess
import sys

from hybrid.cli import main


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
