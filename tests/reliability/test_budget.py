"""Budgets and interruption: SIGINT keeps the best so far, writes the report and
exits 130; the time limit cuts a level-2 solve that would overrun; the MCTS node
cap bounds the tree. No wall-clock assertions: a cut is asserted by what the
report says, and blocking fakes would hang the test (pytest timeout) otherwise."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import hybrid

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
DOMAIN = ROOT / "pddl/tower/domain.pddl"
PROBLEM = ROOT / "pddl/tower/tower-6-s0.pddl"
SCENE = ROOT / "geometry/tower-6-s0.yaml"


def _start(tmp_path, *extra, slow_keyframes=False, problem=PROBLEM, scene=SCENE):
    out = tmp_path / "r.json"
    cmd = [sys.executable, str(HERE / "sigint_driver.py")]
    if slow_keyframes:
        cmd.append("--slow-keyframes")
    cmd += ["plan", str(DOMAIN), str(problem), "--scene", str(scene), "--json", str(out),
            "--quiet", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    return proc, out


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


def test_sigint_during_search_keeps_best_and_exits_130(tmp_path):
    # 25 objects: MCTS cannot exhaust the tree before the signal arrives (tower-6 it can)
    proc, out = _start(tmp_path, "--search-opt", "rollouts=1000000", "--levels", "end",
                       problem=ROOT / "pddl/tower/tower-25-s0.pddl",
                       scene=ROOT / "geometry/tower-25-s0.yaml")
    _wait_for(proc, "best")
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "interrupted"
    assert doc["search"]["interrupted_in"] == "search"
    assert doc["plan"], "the best candidate found before the interrupt is reported"
    assert doc["levels"]["end"]["feasible"] is True
    assert doc["objective"] is not None and doc["objective"] > 0
    assert doc["search"]["evaluated"] >= 1
    assert "interrupted" in stderr


def test_sigint_during_keyframes_skips_the_rest(tmp_path):
    proc, out = _start(tmp_path, "--search-opt", "rollouts=20", slow_keyframes=True)
    _wait_for(proc, "keyframes")
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    doc = json.loads(out.read_text())
    assert doc["stop_reason"] == "interrupted"
    assert doc["search"]["interrupted_in"] == "keyframes"
    assert doc["feasible"] is False  # a cut candidate is never called feasible
    assert doc["plan"] and doc["levels"]["end"]["feasible"]
    assert doc["levels"]["keyframes"] is None and doc["levels"]["path"] is None
    assert doc["tried"][-1]["pruned"] == "interrupted during keyframes"


class _BlockingKeyframes:
    """Level 1 from the real backend; level 2 never returns on its own."""

    def __init__(self, inner):
        self.inner = inner
        self.name = "blocking"

    def end_state(self, skeleton):
        return self.inner.end_state(skeleton)

    def keyframes(self, skeleton, end):
        time.sleep(600)
        raise AssertionError("the time limit did not cut level 2")

    def path(self, skeleton, kf):
        raise AssertionError("path after a cut")


def test_time_limit_cuts_an_overrunning_level(tower6_problem):
    problem = tower6_problem
    be = _BlockingKeyframes(problem.backend())
    sol = hybrid.plan(problem, search_options=["rollouts=20"], time_limit=1.5, backend=be)
    assert sol.stop_reason == "time-limit"
    assert sol.search["interrupted_in"] == "keyframes"
    assert not sol.feasible
    assert sol.plan and sol.end is not None and sol.end.feasible  # the best so far
    assert sol.tried[-1]["pruned"] == "time-limit during keyframes"


def test_time_limit_stops_search_with_its_best():
    problem = hybrid.load(DOMAIN, ROOT / "pddl/tower/tower-12-s0.pddl",
                          scene=ROOT / "geometry/tower-12-s0.yaml")
    sol = hybrid.plan(problem, search_options=["rollouts=100000000"], time_limit=1.5,
                      levels="end")
    assert sol.stop_reason == "time-limit"
    assert sol.feasible and sol.plan


def test_mcts_node_cap_bounds_the_tree(tower6_problem):
    from hybrid.search import Limits, SearchProblem, make_strategy

    problem = tower6_problem
    sizes = {}
    for cap in (5, 50):
        strat = make_strategy("mcts", [f"node_cap={cap}", "rollouts=120"])
        res = strat.search(SearchProblem(task=problem.task, backend=problem.backend(),
                                         limits=Limits(seed=0)))
        sizes[cap] = res
    # at the cap the tree stops growing: generated nodes = the cap (root included)
    assert sizes[5].generated <= 5
    assert sizes[50].generated <= 50
    assert sizes[5].iterations == sizes[50].iterations == 120  # rollouts go on from the frontier
    assert sizes[5].found and sizes[50].found


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_time_limit_is_input_error(bad, tower6_problem):
    from hybrid.errors import InputError

    with pytest.raises(InputError, match="time limit"):
        hybrid.plan(tower6_problem, time_limit=bad)


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX interval timers")
def test_hard_deadline_comes_again_when_its_exception_is_swallowed():
    """A signal handler's exception can land in a destructor, where Python prints and
    drops it: the deadline must then fire again, and never after its block is left."""
    from hybrid.api import _hard_deadline, _TimeUp

    swallowed = False
    t0 = time.perf_counter()
    with pytest.raises(_TimeUp), _hard_deadline(time.perf_counter() + 0.05):
        try:
            while time.perf_counter() - t0 < 2.0:
                pass
        except _TimeUp:
            swallowed = True  # as a __del__ would
        while time.perf_counter() - t0 < 2.0:
            time.sleep(0.001)
    assert swallowed and time.perf_counter() - t0 < 1.0
    # left normally: no alarm afterwards
    with _hard_deadline(time.perf_counter() + 0.02):
        pass
    time.sleep(0.15)


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX interval timers")
def test_hard_deadline_turns_an_error_its_interrupt_caused_into_the_time_limit():
    """trimesh catches BaseException around its submodule imports and fails later with
    a TypeError of its own; ``hybrid bench budget`` at 2 s once ended in that
    traceback (exit 1, no report) when the deadline fell on ``import trimesh``."""
    from hybrid.api import _hard_deadline, _TimeUp

    def library_that_wraps_interrupts():
        try:
            while True:
                time.sleep(0.001)
        except BaseException as exc:  # as trimesh's ExceptionWrapper does
            wrapped = exc
        return wrapped | None  # TypeError

    with pytest.raises(_TimeUp) as info, _hard_deadline(time.perf_counter() + 0.02):
        library_that_wraps_interrupts()
    assert isinstance(info.value.__cause__, TypeError)
    # an error before the deadline stays that error
    with pytest.raises(ZeroDivisionError), _hard_deadline(time.perf_counter() + 5.0):
        1 / 0
