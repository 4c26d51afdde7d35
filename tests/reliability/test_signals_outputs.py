"""Issue 19: SIGTERM is SIGINT with exit 143; a signal while loading still writes a
report; a signal while the report is written waits for it; the time limit counts
from the process's start; outputs never clobber each other or the inputs; a kill
never leaves a truncated recording in place of the old one."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hybrid.cli import main

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
TOWER = ROOT / "pddl/tower/domain.pddl"
T6, S6 = ROOT / "pddl/tower/tower-6-s0.pddl", ROOT / "geometry/tower-6-s0.yaml"
T25, S25 = ROOT / "pddl/tower/tower-25-s0.pddl", ROOT / "geometry/tower-25-s0.yaml"
BW = ROOT / "pddl/blocksworld/domain.pddl"
B4 = ROOT / "pddl/blocksworld/blocks-4.pddl"


def _driver(stage: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(HERE / "signal_driver.py"), stage, "plan", *args,
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)


def _wait_for(proc, word: str, limit: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        line = proc.stdout.readline()
        if not line:
            break
        if line.strip() == word:
            return
    proc.kill()
    raise AssertionError(f"never saw {word!r}: {proc.stderr.read()}")


def test_sigterm_during_search_keeps_best_and_exits_143(tmp_path):
    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, str(HERE / "sigint_driver.py"), "plan", str(TOWER),
                             str(T25), "--scene", str(S25), "--search-opt", "rollouts=1000000",
                             "--levels", "end", "--json", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    _wait_for(proc, "best")
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "SIGTERM" in stderr
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "interrupted" and doc["search"]["signal"] == "SIGTERM"
    assert doc["search"]["interrupted_in"] == "search" and doc["plan"]


def test_timeout_command_leaves_a_report(tmp_path):
    # `timeout` sends SIGTERM: this used to end the run at once with no report
    out = tmp_path / "r.json"
    r = subprocess.run(["timeout", "8", sys.executable, "-m", "hybrid", "plan", str(TOWER), str(T25),
                        "--scene", str(S25), "--search-opt", "rollouts=1000000000", "--levels", "end",
                        "--json", str(out), "--quiet"], check=False, capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert r.returncode == 124, r.stderr  # timeout's own code for "it timed out"
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "interrupted" and doc["search"]["signal"] == "SIGTERM"


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_loading_writes_a_report(tmp_path, sig, code):
    out = tmp_path / "r.json"
    proc = _driver("--slow-load", str(TOWER), str(T6), "--scene", str(S6), "--json", str(out))
    _wait_for(proc, "loading")
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "while loading" in stderr
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "interrupted" and doc["search"]["interrupted_in"] == "loading"
    assert doc["plan"] == [] and not doc["feasible"] and doc["inputs"]["problem"] == str(T6)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_while_the_process_starts_writes_a_report(tmp_path, sig, code):
    # the imports and the parser take about a second before `hybrid plan` runs:
    # `timeout 1 hybrid plan ...` left nothing (SIGTERM's default), Ctrl-C a traceback-free 130
    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, str(HERE / "signal_driver.py"), "--slow-start", "--own-process",
                             "plan", str(TOWER), str(T6), "--scene", str(S6), "--json", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    _wait_for(proc, "starting")
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert "while loading" in stderr and "Traceback" not in stderr
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "interrupted" and doc["search"]["interrupted_in"] == "loading"
    assert doc["search"]["signal"] == signal.Signals(sig).name


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, -signal.SIGTERM), (signal.SIGINT, 130)])
def test_a_signal_while_another_command_starts_acts_as_before(sig, code):
    proc = subprocess.Popen([sys.executable, str(HERE / "signal_driver.py"), "--slow-start", "--own-process",
                             "check", str(BW), str(B4)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    _wait_for(proc, "starting")
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr


def test_signals_during_the_write_wait_for_it(tmp_path):
    out = tmp_path / "r.json"
    proc = _driver("--slow-write", str(BW), str(B4), "--json", str(out))
    _wait_for(proc, "writing")
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert "written" in stdout.split(), stderr
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr
    doc = json.loads(out.read_text())  # whole, valid JSON
    assert doc["plan"]


def test_signals_after_the_write_keep_the_first_signals_exit_code(tmp_path):
    # SIGTERM, then Ctrl-C held down: once the report was written, a SIGINT during the
    # interpreter's exit (which resets Python's handlers to the default) killed the
    # process by SIGINT (-2: the shell's 130) instead of exit 143
    out = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, str(HERE / "signal_driver.py"), "--slow-write", "--own-process",
                             "plan", str(BW), str(B4), "--json", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    _wait_for(proc, "writing")
    os.kill(proc.pid, signal.SIGTERM)
    time.sleep(0.3)  # (both pending at once, Python would run SIGINT's handler first)
    sent = 0
    while proc.poll() is None and sent < 1000:
        try:
            os.kill(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            break
        sent += 1
        time.sleep(0.01)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, (proc.returncode, sent, stderr)
    assert json.loads(out.read_text())["plan"]


def test_kill_during_the_recording_keeps_the_old_one(tmp_path):
    pytest.importorskip("rerun")
    from hybrid.viz.rerun_log import read_back

    rrd = tmp_path / "old.rrd"
    rrd.write_bytes(b"the user's old recording")
    proc = _driver("--slow-keyframes", str(TOWER), str(T6), "--scene", str(S6), "--search-opt",
                   "rollouts=20", "--rerun", str(rrd))
    _wait_for(proc, "keyframes")
    proc.kill()
    proc.communicate(timeout=60)
    assert rrd.read_bytes() == b"the user's old recording"  # was overwritten at start
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".old.rrd.")]
    assert left, list(tmp_path.iterdir())
    # the next run removes the leftover of the killed one and replaces the recording whole
    assert main(["plan", str(TOWER), str(T6), "--scene", str(S6), "--search-opt", "rollouts=5",
                 "--levels", "end", "--rerun", str(rrd), "--quiet"]) in (0, 1)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".old.rrd.")]
    assert "/world/objects/c1/shape" in read_back(rrd)


def test_time_limit_counts_from_process_start(tmp_path):
    out = tmp_path / "r.json"
    limit = 6.0  # (loading takes 2-4 s on a busy 2-core machine)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "hybrid", "plan", str(TOWER), str(T6), "--scene",
                        str(S6), "--search-opt", "rollouts=1000000000", "--time-limit", str(limit),
                        "--json", str(out), "--quiet"], check=False, capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    wall = time.perf_counter() - t0
    assert r.returncode in (0, 1), r.stderr
    assert wall <= limit * 1.1 + 1.0, wall
    doc = json.loads(out.read_text())
    assert doc["inputs"]["time_limit"] == limit
    assert doc["search"]["plan_time_limit"] < limit  # loading came out of the budget


def test_time_limit_shorter_than_loading_still_reports(tmp_path):
    out = tmp_path / "r.json"
    r = subprocess.run([sys.executable, "-m", "hybrid", "plan", str(TOWER), str(T6), "--scene",
                        str(S6), "--time-limit", "0.3", "--json", str(out), "--quiet"],
                       check=False, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "time-limit" and doc["search"]["interrupted_in"] in ("loading", "search")


# ----------------------------------------------------------------------------- outputs


@pytest.mark.parametrize("opts", [
    ("--json", "{same}", "--rerun", "{same}"),
    ("--json", "{same}", "--png", "{same}"),
    ("--json", "{problem}"),
    ("--json", "{domain}"),
    ("--png", "{link}"),
])
def test_outputs_never_clobber_each_other_or_inputs(tmp_path, capsys, opts):
    problem = tmp_path / "b4.pddl"
    problem.write_bytes(B4.read_bytes())
    domain = tmp_path / "domain.pddl"
    domain.write_bytes(BW.read_bytes())
    os.link(problem, tmp_path / "link.png")  # a hard link to the problem
    before = {p: p.read_bytes() for p in (problem, domain)}
    fill = {"same": str(tmp_path / "x.out"), "problem": str(problem),
            "domain": str(tmp_path / "sub" / ".." / "domain.pddl"), "link": str(tmp_path / "link.png")}
    args = [a.format(**fill) for a in opts]
    assert main(["plan", str(domain), str(problem), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert "would overwrite" in err
    assert {p: p.read_bytes() for p in before} == before
    assert not (tmp_path / "x.out").exists()


def test_trailing_slash_is_a_directory(tmp_path, capsys):
    d = tmp_path / "newdir"
    assert main(["plan", str(BW), str(B4), "--quiet", "--json", f"{d}/"]) == 0
    assert json.loads((d / "blocks-4.json").read_text())["plan"]
    assert main(["validate", str(BW), str(B4), str(d / "blocks-4.json"), "--json",
                 f"{tmp_path}/other/"]) == 2
    assert "ends with '/'" in capsys.readouterr().err
    assert not (tmp_path / "other").exists()


def test_a_failed_write_is_one_message_and_exit_2(tmp_path, capsys, monkeypatch):
    import hybrid.io

    def full(path, obj):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(hybrid.io, "atomic_write_json", full)
    out = tmp_path / "r.json"
    assert main(["plan", str(BW), str(B4), "--quiet", "--json", str(out)]) == 2
    cap = capsys.readouterr()
    assert "plan (" in cap.out  # the report was computed and summarized
    assert f"--json could not be written to {out}: No space left on device" in cap.err


def test_stale_temporary_files_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".r.json.{dead.pid}.abc123.tmp"
    stale.write_text("{ half a rep")
    mine = tmp_path / f".r.json.{os.getpid()}.abc123.tmp"  # a live writer's: kept
    mine.write_text("{")
    assert main(["plan", str(BW), str(B4), "--quiet", "--json", str(tmp_path / "r.json")]) == 0
    assert not stale.exists() and mine.exists()


def test_validate_json_must_not_be_the_report(tmp_path, capsys):
    report = tmp_path / "r.json"
    assert main(["plan", str(BW), str(B4), "--quiet", "--json", str(report)]) == 0
    before = report.read_bytes()
    assert main(["validate", str(BW), str(B4), str(report), "--json", str(report)]) == 2
    assert "would overwrite the report file" in capsys.readouterr().err
    assert report.read_bytes() == before


def test_an_in_process_call_counts_its_budget_from_the_call(tmp_path):
    # main(argv) in a long-lived process (a notebook, a test): not from the process start
    from hybrid.cli import process_start

    age = time.perf_counter() - process_start()
    if age < 3.0:
        time.sleep(3.0 - age)
    out = tmp_path / "r.json"
    assert main(["plan", str(BW), str(B4), "--quiet", "--time-limit", "2", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["plan"] and doc["search"].get("interrupted_in") is None


def test_an_output_that_is_a_device_or_fifo_is_refused_and_kept(tmp_path, capsys):
    # the write goes to a temporary file renamed over the output: with a writable
    # directory (root's /dev) `--json /dev/full` replaced the device with the report
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert main(["plan", str(BW), str(B4), "--quiet", "--json", str(fifo)]) == 2
    assert "not a regular file" in capsys.readouterr().err
    assert fifo.is_fifo()
