"""Issue 19: sweep workers die with their driver (kill -9 or SIGTERM), and a
second writer of the same --out is refused (exit 2) instead of duplicating rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hybrid.cli import main
from hybrid.errors import InputError
from hybrid.scale.executor import InlineExecutor
from hybrid.scale.sweep import run_sweep
from hybrid.scale.testing import FaultUnit

psutil = pytest.importorskip("psutil")
ROOT = Path(__file__).resolve().parents[2]

_DRIVER = r"""
import json, sys, time
from multiprocessing import resource_tracker
from hybrid.scale.executor import LocalExecutor
from hybrid.scale.testing import FaultUnit
ex = LocalExecutor(2)
futs = [ex.submit(FaultUnit(f"u{i}", "ok", i, delay=600)) for i in range(2)]
time.sleep(2.0)  # (the workers import and pick their units up)
tracker = getattr(resource_tracker._resource_tracker, "_pid", None)
print(json.dumps({"workers": list(ex._pool._processes), "tracker": tracker}), flush=True)
time.sleep(600)
"""


def _gone(pids, limit=20.0) -> list[int]:
    t0 = time.monotonic()
    alive = list(pids)
    while alive and time.monotonic() - t0 < limit:
        alive = [p for p in alive if psutil.pid_exists(p)
                 and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        time.sleep(0.2)
    return alive


def test_workers_die_with_a_killed_driver():
    proc = subprocess.Popen([sys.executable, "-c", _DRIVER], stdout=subprocess.PIPE, text=True,
                            cwd=ROOT)
    info = json.loads(proc.stdout.readline())
    pids = list(info["workers"]) + ([info["tracker"]] if info["tracker"] else [])
    assert len(info["workers"]) == 2
    assert all(psutil.pid_exists(p) for p in pids)
    proc.kill()  # SIGKILL: the driver cleans nothing up
    proc.wait(timeout=30)
    try:
        assert _gone(pids) == []
    finally:
        for p in pids:
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass


def test_sigterm_ends_a_sweep_and_its_workers(tmp_path):
    out = tmp_path / "rows.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "hybrid", "sweep", "--instances", "tower:12",
                             "--count", "2", "--search-opt", "rollouts=100000000", "--time-limit",
                             "120", "--workers", "1", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    me = psutil.Process(proc.pid)
    t0 = time.monotonic()
    kids: list = []
    while time.monotonic() - t0 < 60 and not kids:
        kids = [k for k in me.children(recursive=True) if "resource_tracker" not in " ".join(k.cmdline())]
        time.sleep(0.2)
    assert kids, "no worker started"
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    assert _gone([k.pid for k in kids]) == []


_HOLDER = r"""
import sys
from hybrid.scale.executor import InlineExecutor
from hybrid.scale.sweep import run_sweep
from hybrid.scale.testing import FaultUnit
run_sweep([FaultUnit("slow", "ok", 1, delay=30), FaultUnit("b", "ok", 2)], InlineExecutor(),
          sys.argv[1], on_start=lambda total, skipped: print("started", flush=True))
"""


def test_a_second_writer_of_the_same_out_is_refused(tmp_path, capsys):
    out = tmp_path / "rows.jsonl"
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdout=subprocess.PIPE,
                              text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "started"
        with pytest.raises(InputError, match="another sweep is writing"):
            run_sweep([FaultUnit("b", "ok", 2)], InlineExecutor(), out, resume=True)
        assert main(["sweep", "--instances", "tower:3", "--count", "1", "--executor", "inline",
                     "--out", str(out), "--resume", "--quiet"]) == 2
        assert "another sweep is writing" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
    # the lock goes with its holder: the file is usable again
    res = run_sweep([FaultUnit("b", "ok", 2)], InlineExecutor(), out, resume=True)
    assert res.computed == 1


def test_summary_json_must_not_be_the_rows_file(tmp_path, capsys):
    out = tmp_path / "rows.jsonl"
    assert main(["sweep", "--instances", "tower:3", "--count", "1", "--executor", "inline",
                 "--out", str(out), "--summary-json", str(out), "--quiet"]) == 2
    assert "would overwrite --out" in capsys.readouterr().err


_PARALLEL_DRIVER = r"""
import json, sys, threading, time
import psutil
import hybrid
from pathlib import Path
root = Path(sys.argv[1])
problem = hybrid.load(root / "pddl/tower/domain.pddl", root / "pddl/tower/tower-12-s0.pddl",
                      scene=root / "geometry/tower-12-s0.yaml")
def report():
    time.sleep(8.0)  # the trees are built and searching their first round
    kids = [c.pid for c in psutil.Process().children() if "resource_tracker" not in " ".join(c.cmdline())]
    print(json.dumps(kids), flush=True)
threading.Thread(target=report, daemon=True).start()
hybrid.plan(problem, search="mcts-parallel", search_options=["workers=2", "rounds=1", "rollouts=none"],
            levels="end", time_limit=600)
"""


def test_mcts_parallel_trees_die_with_a_killed_driver():
    """Issue 19: a tree mid-round reads no pipe; the parent-death watch ends it."""
    proc = subprocess.Popen([sys.executable, "-c", _PARALLEL_DRIVER, str(ROOT)], stdout=subprocess.PIPE,
                            text=True, cwd=ROOT)
    kids = json.loads(proc.stdout.readline())
    try:
        assert len(kids) >= 2 and all(psutil.pid_exists(p) for p in kids)
        proc.kill()  # SIGKILL: no cleanup in the driver
        proc.wait(timeout=30)
        assert _gone(kids) == []
    finally:
        for p in kids:
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass
