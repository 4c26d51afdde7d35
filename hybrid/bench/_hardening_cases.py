"""The cases of ``hybrid bench hardening`` (issue 19, one per bullet of its "Why").

Each case function builds its input in ``ctx.tmp``, runs the CLI and returns
``(observed, ok)``. ``expected`` is the outcome the issue's "What to build" asks
for, in the words of the README / the command's docstring; ``test`` the unit test
of the suite that covers the same item."""

from __future__ import annotations

import copy
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from hybrid.bench.hardening import (
    ROOT,
    Case,
    Child,
    Ctx,
    Proc,
    alive,
    descendants,
    kill_tree,
    running,
    wait_gone,
)

TOWER = ROOT / "pddl/tower/domain.pddl"
T3, S3 = ROOT / "pddl/tower/tower-3.pddl", ROOT / "geometry/tower-3.yaml"
T6, S6 = ROOT / "pddl/tower/tower-6-s0.pddl", ROOT / "geometry/tower-6-s0.yaml"
T25, S25 = ROOT / "pddl/tower/tower-25-s0.pddl", ROOT / "geometry/tower-25-s0.yaml"
BW, B4 = ROOT / "pddl/blocksworld/domain.pddl", ROOT / "pddl/blocksworld/blocks-4.pddl"

CASES: list[Case] = []


def case(group: str, expected: str, test: str = "") -> Callable:
    def deco(fn: Callable[[Ctx], tuple[str, bool]]) -> Callable:
        CASES.append(Case(fn.__name__.replace("_", "-"), group, expected, fn, test))
        return fn

    return deco


def _refused(p: Proc, *words: str, limit_s: float | None = None, rss_mb: float | None = None) -> bool:
    """Exit 2, one message with ``words`` (case-insensitive), no traceback, within the limits."""
    text = (p.stderr + p.stdout).lower()
    return (p.rc == 2 and not p.traceback and all(w.lower() in text for w in words)
            and (limit_s is None or p.wall_s <= limit_s) and (rss_mb is None or p.peak_rss_mb <= rss_mb))


# ------------------------------------------------------------------ scenes

def _tower3_scene(ctx: Ctx, c1: str, name: str = "scene.yaml") -> Path:
    """tower-3's scene with the line of ``c1`` replaced."""
    lines = [ln for ln in S3.read_text().splitlines() if not ln.strip().startswith("c1:")]
    i = next(k for k, ln in enumerate(lines) if ln.strip().startswith("c2:"))
    lines.insert(i, f"  c1: {c1}")
    return ctx.write(name, "\n".join(lines) + "\n")


def _scene_value_case(ctx: Ctx, c1: str, *words: str) -> tuple[str, bool]:
    p = ctx.hybrid("check", TOWER, T3, "--scene", _tower3_scene(ctx, c1), timeout=60)
    return p.brief(), _refused(p, *words)


G_CRASH = "crashes and runaway resources"
G_OUT = "outputs"
G_SIG = "budgets and signals"
G_SWEEP = "sweeps"
G_VAL = "the validator"
G_SMALL = "smaller"
BOUND = "exit 2 naming the field and the 1e4 m limit, before fcl (was: segfault, rc 139)"


@case(G_CRASH, "scene size 1e300: " + BOUND, "world/test_scene_limits.py::test_huge_size_is_refused_in_the_cli")
def size_1e300(ctx: Ctx) -> tuple[str, bool]:
    return _scene_value_case(ctx, "{shape: cylinder, size: [1e300, 0.2], position: [-1.0, -0.99, 0.7]}",
                             "objects.c1.size", "10000")


@case(G_CRASH, "scene position 1e300: " + BOUND, "world/test_scene_limits.py::test_huge_magnitudes_are_refused_before_fcl")
def position_1e300(ctx: Ctx) -> tuple[str, bool]:
    return _scene_value_case(ctx, "{shape: cylinder, size: [0.05, 0.2], position: [1e300, -0.99, 0.7]}",
                             "objects.c1.position[0]", "10000")


@case(G_CRASH, "scene position 1e200: " + BOUND, "world/test_scene_limits.py::test_huge_magnitudes_are_refused_before_fcl")
def position_1e200(ctx: Ctx) -> tuple[str, bool]:
    return _scene_value_case(ctx, "{shape: cylinder, size: [0.05, 0.2], position: [-1.0, 1e200, 0.7]}",
                             "objects.c1.position[1]", "10000")


def _bomb(levels: int = 9, in_field: bool = False) -> str:
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * 10) + "]"]  # 10**9 strings once expanded
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]")
    body = "\n".join("  " + ln for ln in lines)
    if in_field:
        return ("robot: default\nbomb:\n" + body + "\nobjects:\n"
                f"  c1: {{shape: cylinder, size: *a{levels - 1}, position: [0, 0, 0.7]}}\n")
    return "robot: default\nobjects: {}\nbomb:\n" + body + "\n"


BOMB_MEM_GIB = 2.0


def _bomb_case(ctx: Ctx, in_field: bool) -> tuple[str, bool]:
    s = ctx.write("bomb.yaml", _bomb(in_field=in_field))
    p = ctx.hybrid("check", TOWER, T3, "--scene", s, timeout=60, mem_gib=BOMB_MEM_GIB)
    size = s.stat().st_size
    return (f"{size} B file, RLIMIT_AS {BOMB_MEM_GIB:g} GiB: " + p.brief(rss=True),
            _refused(p, "aliases expand to more than", limit_s=30) and size < 2000)


@case(G_CRASH, "YAML alias bomb under 2 KB (9 levels of 10 aliases: 10^9 nodes; the issue's was 1.5 KB), `hybrid check` under a 2 GiB memory limit: exit 2 "
      "(aliases expand to at most 100k nodes) in seconds (was: past 23 GB in 10 min)",
      "world/test_scene_limits.py::test_alias_bomb_is_refused_under_a_memory_limit[False]")
def alias_bomb(ctx: Ctx) -> tuple[str, bool]:
    return _bomb_case(ctx, False)


@case(G_CRASH, "the alias bomb used inside a field (`size: *a8`), 2 GiB limit: exit 2 in seconds "
      "(was: never finished)", "world/test_scene_limits.py::test_alias_bomb_is_refused_under_a_memory_limit[True]")
def alias_bomb_in_field(ctx: Ctx) -> tuple[str, bool]:
    return _bomb_case(ctx, True)


@case(G_CRASH, "100k nested `[` in a scene: exit 2 (nesting at most 64 deep), line 1 (was: RecursionError "
      "traceback)", "world/test_scene_limits.py::test_deep_nesting_is_one_error")
def nested_100k(ctx: Ctx) -> tuple[str, bool]:
    s = ctx.write("deep.yaml", "objects: " + "[" * 100_000 + "]" * 100_000 + "\n")
    p = ctx.hybrid("check", TOWER, T3, "--scene", s, timeout=60)
    return p.brief(), _refused(p, "nested deeper than")


@case(G_CRASH, "100k-object scene (7 MB) against the 6-object tower problem: exit 2 before any geometry, "
      "in seconds (was: unfinished after 15 min)",
      "world/test_scene_limits.py::test_a_scene_far_larger_than_its_problem_is_refused_before_parsing")
def scene_100k_vs_6(ctx: Ctx) -> tuple[str, bool]:
    rows = "".join(f"  p{i}: {{shape: cylinder, size: [0.0005, 0.2], position: [0, 0, 0.7]}}\n"
                   for i in range(100_000))
    s = ctx.write("big.yaml", S6.read_text() + rows)
    p = ctx.hybrid("check", TOWER, T6, "--scene", s, timeout=120)
    return (f"{s.stat().st_size / 2**20:.1f} MiB: " + p.brief(rss=True),
            _refused(p, "scene", limit_s=20))


_LINEAR_DOMAIN = """(define (domain spread)
  (:requirements :strips :typing)
  (:types surface piece)
  (:predicates (done ?x - piece))
  (:action finish :parameters (?x - piece) :precondition (not (done ?x)) :effect (done ?x)))
"""


def _spread(ctx: Ctx, n: int) -> tuple[Path, Path, Path]:
    """``n`` cylinders on one table (a grid), and a problem naming them all."""
    side = math.ceil(math.sqrt(n))
    step = 1.9 / side
    rows = [f"  p{i}: {{shape: cylinder, size: [{0.4 * step:.4f}, 0.1], position: "
            f"[{-0.95 + step * (i % side):.4f}, {-0.95 + step * (i // side):.4f}, 0.65]}}\n"
            for i in range(n)]
    s = ctx.write(f"spread-{n}.yaml", "robot: default\nobjects:\n  table: {shape: box, size: [2.0, 2.0, 0.04], "
                  "position: [0, 0, 0.58], fixed: true}\n" + "".join(rows))
    d = ctx.write("spread.pddl", _LINEAR_DOMAIN)
    prob = ctx.write(f"spread-{n}.pddl", "(define (problem spread) (:domain spread)\n  (:objects table - surface "
                     + " ".join(f"p{i}" for i in range(n)) + " - piece)\n  (:init)\n  (:goal (and "
                     + " ".join(f"(done p{i})" for i in range(n)) + ")))\n")
    return d, prob, s


@case(G_CRASH, "support check near-linear: a 1000-object scene (the object cap) on one table checked, exit 0, "
      "time about 4x that of 250 objects, not 16x (was: quadratic)",
      "world/test_scene_limits.py::test_support_check_is_near_linear")
def support_near_linear(ctx: Ctx) -> tuple[str, bool]:
    walls = {}
    out = []
    for n in (250, 999):  # (999 pieces and the table: the cap)
        d, prob, s = _spread(ctx, n)
        # the scene load alone, in its own process (the CLI's process start would hide it)
        code = ("import sys, time; from hybrid.symbolic import load_task; from hybrid.world import load_scene; "
                "t = load_task(sys.argv[1], sys.argv[2]); t0 = time.perf_counter(); "
                "load_scene(sys.argv[3], task=t); print(time.perf_counter() - t0)")
        q = ctx.run([sys.executable, "-c", code, d, prob, s], timeout=120)
        p = ctx.hybrid("check", d, prob, "--scene", s, timeout=120)
        try:
            walls[n] = float(q.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            return f"n={n}: " + q.brief(), False
        out.append(f"n={n}: `hybrid check` {p.brief()}; load_scene {walls[n]:.2f} s")
        if p.rc != 0:
            return "; ".join(out), False
    ratio = walls[999] / max(walls[250], 1e-3)
    return "; ".join(out) + f"; ratio {ratio:.1f}", ratio < 9.0


def _many_objects(n: int) -> str:
    return ("(define (problem many) (:domain tower)\n  (:objects side target - table\n    "
            + " ".join(f"c{i}" for i in range(n)) + " - cylinder)\n  (:init (handempty) (build-on target))\n"
            "  (:goal (handempty)))\n")


@case(G_CRASH, "36 KB problem with 5000 objects, `hybrid check`: exit 2 naming the 1000-object cap and "
      "--max-objects, before parsing, in seconds (was: past 300 s and 11.4 GB)",
      "test_resource_guards.py::test_5000_objects_refused_before_parsing")
def objects_5000(ctx: Ctx) -> tuple[str, bool]:
    prob = ctx.write("p5000.pddl", _many_objects(5000))
    p = ctx.hybrid("check", TOWER, prob, timeout=60)
    return (f"{prob.stat().st_size / 1024:.0f} KB: " + p.brief(rss=True),
            _refused(p, "1000", "--max-objects", limit_s=20, rss_mb=1000))


@case(G_CRASH, "13 MB problem with 1.6M objects (under the 16 MiB file guard): exit 2 naming the cap, "
      "in seconds (was: past 300 s)", "test_resource_guards.py::test_5000_objects_refused_before_parsing")
def objects_1_6m(ctx: Ctx) -> tuple[str, bool]:
    prob = ctx.write("p1600k.pddl", _many_objects(1_600_000))
    p = ctx.hybrid("plan", TOWER, prob, "--quiet", timeout=60)
    return (f"{prob.stat().st_size / 2**20:.1f} MiB: " + p.brief(rss=True),
            _refused(p, "1000", "--max-objects", limit_s=20, rss_mb=1000))


@case(G_CRASH, "the cap in the Python API: `hybrid.load` of the 5000-object problem raises InputError "
      "naming the cap (HYBRID_MAX_OBJECTS)", "test_resource_guards.py::test_the_python_api_honours_the_cap")
def objects_cap_api(ctx: Ctx) -> tuple[str, bool]:
    prob = ctx.write("p5000.pddl", _many_objects(5000))
    code = ("import sys, hybrid\nfrom hybrid.errors import InputError\ntry:\n    hybrid.load(sys.argv[1], sys.argv[2])\n"
            "except InputError as e:\n    print('InputError:', e, file=sys.stderr); sys.exit(2)\n")
    p = ctx.run([sys.executable, "-c", code, TOWER, prob], timeout=60)
    return p.brief(rss=True), _refused(p, "InputError", "1000", "HYBRID_MAX_OBJECTS", limit_s=20)


# ------------------------------------------------------------------ outputs

def _copy_inputs(ctx: Ctx) -> tuple[Path, Path]:
    return ctx.write("domain.pddl", BW.read_text()), ctx.write("b4.pddl", B4.read_text())


def _clash(ctx: Ctx, *opts: str) -> tuple[str, bool]:
    d, prob = _copy_inputs(ctx)
    before = {p: p.read_bytes() for p in (d, prob)}
    p = ctx.hybrid("plan", d, prob, "--quiet", *opts, timeout=60)
    kept = all(q.read_bytes() == b for q, b in before.items())
    made = sorted(x.name for x in ctx.tmp.iterdir() if x not in before and not x.name.startswith(".out")
                  and not x.name.startswith(".err"))
    return (p.brief() + f"; inputs unchanged: {kept}; new files: {made or 'none'}",
            _refused(p, "would overwrite") and kept and not made)


@case(G_OUT, "`--json X --rerun X`: exit 2 before anything runs, nothing written",
      "reliability/test_signals_outputs.py::test_outputs_never_clobber_each_other_or_inputs")
def json_eq_rerun(ctx: Ctx) -> tuple[str, bool]:
    return _clash(ctx, "--json", "x.out", "--rerun", "x.out")


@case(G_OUT, "`--json X --png X`: exit 2 before anything runs, nothing written",
      "reliability/test_signals_outputs.py::test_outputs_never_clobber_each_other_or_inputs")
def json_eq_png(ctx: Ctx) -> tuple[str, bool]:
    return _clash(ctx, "--json", "x.out", "--png", "x.out")


@case(G_OUT, "`--json` equal to the problem file: exit 2, the problem untouched",
      "reliability/test_signals_outputs.py::test_outputs_never_clobber_each_other_or_inputs")
def json_eq_problem(ctx: Ctx) -> tuple[str, bool]:
    return _clash(ctx, "--json", "b4.pddl")


@case(G_OUT, "`--json` equal to the scene file (spelled `sub/../scene.yaml`): exit 2, the scene untouched",
      "reliability/test_signals_outputs.py::test_outputs_never_clobber_each_other_or_inputs")
def json_eq_scene(ctx: Ctx) -> tuple[str, bool]:
    s = ctx.write("scene.yaml", S3.read_text())
    before = s.read_bytes()
    p = ctx.hybrid("plan", TOWER, T3, "--scene", s, "--quiet", "--json", ctx.tmp / "sub" / ".." / "scene.yaml",
                   timeout=60)
    kept = s.read_bytes() == before
    return p.brief() + f"; scene unchanged: {kept}", _refused(p, "would overwrite") and kept


@case(G_OUT, "`--json /proc/...` (a path that cannot be written): exit 2, one message naming it, no "
      "traceback (was: traceback, exit 1 after the whole run)",
      "reliability/test_signals_outputs.py::test_a_failed_write_is_one_message_and_exit_2")
def json_proc(ctx: Ctx) -> tuple[str, bool]:
    p = ctx.hybrid("plan", BW, B4, "--quiet", "--json", "/proc/hybrid-report.json", timeout=60)
    return p.brief(), _refused(p, "/proc/hybrid-report.json")


@case(G_OUT, "a write that fails after the run (a full disk: every file the process writes is capped at "
      "2 KB, RLIMIT_FSIZE, so the report's write fails with EFBIG): exit 2, one message saying the report was "
      "computed and where it could not go, no temporary file left",
      "reliability/test_signals_outputs.py::test_a_failed_write_is_one_message_and_exit_2")
def json_disk_full(ctx: Ctx) -> tuple[str, bool]:
    p = ctx.hybrid("plan", BW, B4, "--quiet", "--json", "r.json", timeout=60, fsize=2048)
    left = [q.name for q in ctx.tmp.iterdir() if q.name.startswith(".r.json.")]
    return (p.brief() + f"; temporaries left: {len(left)}",
            _refused(p, "the report was computed", "r.json") and not left and not (ctx.tmp / "r.json").exists())


@case(G_OUT, "`--json` naming a FIFO or a device (`/dev/full`, `/dev/null`): exit 2 before the run, the special "
      "file left as it is (found here: as root, whose /dev is writable, `--json /dev/full` renamed the report "
      "over the device; a FIFO stands in for it)",
      "reliability/test_signals_outputs.py::test_an_output_that_is_a_device_or_fifo_is_refused_and_kept")
def json_special_file(ctx: Ctx) -> tuple[str, bool]:
    fifo = ctx.tmp / "pipe"
    os.mkfifo(fifo)
    p = ctx.hybrid("plan", BW, B4, "--quiet", "--json", fifo, timeout=60)
    return p.brief() + f"; still a FIFO: {fifo.is_fifo()}", _refused(p, "not a regular file") and fifo.is_fifo()


@case(G_OUT, "`--json newdir/`: a directory newdir with newdir/PROBLEM.json in it, exit 0 (was: a file "
      "named newdir)", "reliability/test_signals_outputs.py::test_trailing_slash_is_a_directory")
def json_trailing_slash(ctx: Ctx) -> tuple[str, bool]:
    p = ctx.hybrid("plan", BW, B4, "--quiet", "--json", "newdir/", timeout=60)
    d = ctx.tmp / "newdir"
    f = d / "blocks-4.json"
    ok = p.rc == 0 and d.is_dir() and f.is_file() and bool(json.loads(f.read_text()).get("plan"))
    return p.brief() + f"; newdir is a directory: {d.is_dir()}; newdir/blocks-4.json: {f.is_file()}", ok


def _rerun_verify(ctx: Ctx, rrd: Path) -> tuple[bool, str]:
    exe = Path(sys.executable).with_name("rerun")
    if exe.exists():
        v = ctx.run([exe, "rrd", "verify", rrd], timeout=60)
        return v.rc == 0, f"`rerun rrd verify` exit {v.rc}"
    code = ("import sys; from hybrid.viz.rerun_log import read_back; "
            "sys.exit(0 if '/world/objects/c1/shape' in read_back(sys.argv[1]) else 1)")
    v = ctx.run([sys.executable, "-c", code, rrd], timeout=60)
    return v.rc == 0, f"read back exit {v.rc}"


@case(G_OUT, "kill -9 during the recording's write (`--rerun old.rrd`): old.rrd unchanged; the next run "
      "removes the killed run's temporary file and writes a complete recording (`rerun rrd verify`)",
      "reliability/test_signals_outputs.py::test_kill_during_the_recording_keeps_the_old_one")
def rerun_kill9(ctx: Ctx) -> tuple[str, bool]:
    try:
        import rerun  # noqa: F401
    except ImportError:
        return "rerun-sdk not installed: skipped", False
    rrd = ctx.write("old.rrd", b"the user's old recording")
    proc = ctx.start(ctx.argv("plan", TOWER, T6, "--scene", S6, "--search-opt", "rollouts=1000000000",
                              "--time-limit", "100", "--rerun", rrd, "--quiet"))
    t0 = time.monotonic()
    tmp: list[Path] = []
    while time.monotonic() - t0 < 60 and running(proc):
        tmp = [p for p in ctx.tmp.iterdir() if p.name.startswith(".old.rrd.")]
        if tmp and tmp[0].stat().st_size > 1000:
            break
        time.sleep(0.1)
    time.sleep(1.0)
    grown = tmp[0].stat().st_size if tmp else 0
    os.kill(proc.pid, signal.SIGKILL)
    k = ctx.finish(proc, 30)
    kept = rrd.read_bytes() == b"the user's old recording"
    left = [p.name for p in ctx.tmp.iterdir() if p.name.startswith(".old.rrd.")]
    p = ctx.hybrid("plan", TOWER, T6, "--scene", S6, "--search-opt", "rollouts=5", "--levels", "end",
                   "--rerun", rrd, "--quiet", timeout=90)
    after = [q.name for q in ctx.tmp.iterdir() if q.name.startswith(".old.rrd.")]
    verified, how = _rerun_verify(ctx, rrd)
    return ((f"killed (exit {k.rc}) with a {grown} B temporary recording: old.rrd unchanged: {kept}, "
            f"temporaries left: {len(left)}; next run {p.brief()}; temporaries after it: {len(after)}; {how}"),
            bool(tmp) and kept and bool(left) and p.rc in (0, 1) and not after and verified)


@case(G_OUT, "a kill during the JSON write leaves `.r.json.PID.XXXX.tmp`: the next run removes a dead "
      "writer's temporary file (a live writer's is kept)",
      "reliability/test_signals_outputs.py::test_stale_temporary_files_are_removed")
def json_stale_temp(ctx: Ctx) -> tuple[str, bool]:
    q = subprocess.Popen([sys.executable, "-c", "pass"])  # a writer's pid that is gone
    q.wait()
    stale = ctx.write(f".r.json.{q.pid}.abc123.tmp", "{ half a rep")
    live = ctx.write(f".r.json.{os.getpid()}.def456.tmp", "{")  # this checker is alive
    p = ctx.hybrid("plan", BW, B4, "--quiet", "--json", "r.json", timeout=60)
    ok = p.rc == 0 and not stale.exists() and live.exists() and (ctx.tmp / "r.json").exists()
    return p.brief() + f"; dead writer's temporary removed: {not stale.exists()}; live one kept: {live.exists()}", ok


# ------------------------------------------------------------------ budgets and signals

PLAN25 = ("plan", TOWER, T25, "--scene", S25, "--search-opt", "rollouts=1000000000")


@case(G_SIG, "`--time-limit 2` on tower-25 counts from process start: wall <= 2 + 10% + 1 s = 3.2 s, report "
      "written (was 6.4 s); full table: `hybrid bench budget`",
      "reliability/test_signals_outputs.py::test_time_limit_counts_from_process_start")
def time_limit_2(ctx: Ctx) -> tuple[str, bool]:
    p = ctx.hybrid(*PLAN25, "--time-limit", "2", "--json", "r.json", "--quiet", timeout=60)
    f = ctx.tmp / "r.json"
    doc = json.loads(f.read_text()) if f.exists() else {}
    return (p.brief() + f"; stop_reason {doc.get('stop_reason')}",
            p.rc in (0, 1) and p.wall_s <= 3.2 and bool(doc))


def _report(ctx: Ctx, name: str = "r.json") -> dict:
    f = ctx.tmp / name
    try:
        return json.loads(f.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _summ(doc: dict) -> str:
    if not doc:
        return "no report"
    s = doc.get("search") or {}
    return (f"report: stop_reason {doc.get('stop_reason')}, signal {s.get('signal')}, interrupted_in "
            f"{s.get('interrupted_in')}, {len(doc.get('plan') or [])} actions")


def _wait_cpu(proc: Child, seconds: float, limit: float = 60.0) -> None:
    """Until the child has used ``seconds`` of CPU (a busy machine's wall clock says little)."""
    tick = os.sysconf("SC_CLK_TCK")
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit and running(proc):
        try:
            with open(f"/proc/{proc.pid}/stat", encoding="ascii") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if (int(fields[11]) + int(fields[12])) / tick >= seconds:
                return
        except (OSError, ValueError, IndexError):
            return
        time.sleep(0.05)


@case(G_SIG, "SIGTERM during search: stop, keep the best, write the report (`stop_reason: interrupted`, "
      "`signal: SIGTERM`), exit 143 (was: exit 143 at once, no report)",
      "reliability/test_signals_outputs.py::test_sigterm_during_search_keeps_best_and_exits_143")
def sigterm_search(ctx: Ctx) -> tuple[str, bool]:
    proc = ctx.start(ctx.argv(*PLAN25, "--levels", "end", "--json", "r.json", "--quiet"))
    _wait_cpu(proc, 8.0)  # loading is about 3 s of CPU
    os.kill(proc.pid, signal.SIGTERM)
    p = ctx.finish(proc, 60)
    doc = _report(ctx)
    s = doc.get("search") or {}
    return (p.brief() + "; " + _summ(doc),
            p.rc == 143 and not p.traceback and doc.get("stop_reason") == "interrupted"
            and s.get("signal") == "SIGTERM" and s.get("interrupted_in") == "search" and bool(doc.get("plan")))


@case(G_SIG, "`timeout 10 hybrid plan ...` (tower-25, unbounded search): timeout's exit 124 and the report "
      "with the best so far (was: nothing at all)",
      "reliability/test_signals_outputs.py::test_timeout_command_leaves_a_report")
def timeout_10(ctx: Ctx) -> tuple[str, bool]:
    p = ctx.run(["timeout", "10", *ctx.argv(*PLAN25, "--levels", "end", "--json", "r.json", "--quiet")],
                timeout=60)
    doc = _report(ctx)
    return (p.brief() + "; " + _summ(doc),
            p.rc == 124 and doc.get("stop_reason") == "interrupted" and bool(doc.get("plan")))


@case(G_SIG, "`timeout 1 hybrid plan ...` (SIGTERM while the process starts: imports and parser, before "
      "loading proper): a report saying it was interrupted while loading (found here: no report, killed by "
      "SIGTERM's default)", "reliability/test_signals_outputs.py::test_signal_while_the_process_starts_writes_a_report")
def timeout_1_start(ctx: Ctx) -> tuple[str, bool]:
    p = ctx.run(["timeout", "1", *ctx.argv("plan", TOWER, T6, "--scene", S6, "--json", "r.json", "--quiet")],
                timeout=60)
    doc = _report(ctx)
    return (p.brief() + "; " + _summ(doc),
            p.rc == 124 and doc.get("stop_reason") == "interrupted"
            and (doc.get("search") or {}).get("signal") == "SIGTERM")


def _signal_loading(ctx: Ctx, sig: int, code: int) -> tuple[str, bool]:
    d, prob, s = _spread(ctx, 999)  # loading takes seconds (1000 objects, the scene's checks)
    proc = ctx.start(ctx.argv("plan", d, prob, "--scene", s, "--json", "r.json", "--quiet"))
    _wait_cpu(proc, 2.5)  # past the imports (about 1 s of CPU), inside loading
    os.kill(proc.pid, sig)
    p = ctx.finish(proc, 60)
    doc = _report(ctx)
    s_ = doc.get("search") or {}
    return (p.brief() + "; " + _summ(doc),
            p.rc == code and not p.traceback and "while loading" in p.stderr
            and s_.get("interrupted_in") == "loading" and doc.get("stop_reason") == "interrupted")


@case(G_SIG, "SIGINT during loading: a report saying so (`interrupted_in: loading`), exit 130 (was: 130 "
      "without the report)", "reliability/test_signals_outputs.py::test_signal_during_loading_writes_a_report")
def sigint_loading(ctx: Ctx) -> tuple[str, bool]:
    return _signal_loading(ctx, signal.SIGINT, 130)


@case(G_SIG, "SIGTERM during loading: a report saying so, exit 143",
      "reliability/test_signals_outputs.py::test_signal_during_loading_writes_a_report")
def sigterm_loading(ctx: Ctx) -> tuple[str, bool]:
    return _signal_loading(ctx, signal.SIGTERM, 143)


@case(G_SIG, "SIGTERM, then SIGINT every 20 ms until it exits (signals while stopping and while the report "
      "is written): the write is waited for, the report is whole JSON, exit 143",
      "reliability/test_signals_outputs.py::test_signals_during_the_write_wait_for_it")
def signals_during_write(ctx: Ctx) -> tuple[str, bool]:
    proc = ctx.start(ctx.argv(*PLAN25, "--levels", "end", "--json", "r.json", "--report-detail", "--quiet"))
    _wait_cpu(proc, 8.0)
    os.kill(proc.pid, signal.SIGTERM)
    n = 0
    t0 = time.monotonic()
    while running(proc) and time.monotonic() - t0 < 30:
        time.sleep(0.02)
        try:
            os.kill(proc.pid, signal.SIGINT)
            n += 1
        except OSError:
            break
    p = ctx.finish(proc, 60)
    doc = _report(ctx)
    return (f"{n} SIGINTs after the SIGTERM; " + p.brief() + "; " + _summ(doc),
            p.rc == 143 and not p.traceback and doc.get("stop_reason") == "interrupted" and n > 0)


# ------------------------------------------------------------------ sweeps

SWEEP = ("sweep", "--instances", "tower:12", "--count", "2", "--search-opt", "rollouts=100000000",
         "--time-limit", "120", "--quiet")


def _workers(proc: Child, want: int, limit: float = 90.0) -> list[int]:
    """The sweep's descendants once ``want`` of them (resource tracker aside) are up."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit and running(proc):
        kids = descendants(proc.pid)
        workers = [k for k in kids if "resource_tracker" not in _cmdline(k)]
        if len(workers) >= want:
            time.sleep(2.0)  # (they pick their units up)
            return descendants(proc.pid)
        time.sleep(0.2)
    return descendants(proc.pid)


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@case(G_SWEEP, "kill -9 of `hybrid sweep --workers 2`: its workers and the resource tracker end within "
      "20 s (was: alive, about 160 MB each, blocked on a pipe)",
      "scale/test_sweep_hardening.py::test_workers_die_with_a_killed_driver")
def sweep_kill9(ctx: Ctx) -> tuple[str, bool]:
    proc = ctx.start(ctx.argv(*SWEEP, "--workers", "2", "--out", "rows.jsonl"))
    kids = _workers(proc, 2)
    names = sorted({"resource tracker" if "resource_tracker" in _cmdline(k) else "worker" for k in kids})
    try:
        os.kill(proc.pid, signal.SIGKILL)  # the driver only: its children are left to themselves
        ctx.finish(proc, 30)
        left = wait_gone(kids, 20.0)
    finally:
        kill_tree(proc.pid)
        for k in alive(kids):
            os.kill(k, signal.SIGKILL)
    return (f"{len(kids)} children ({', '.join(names)}) before the kill; alive 20 s after: {len(left)}",
            len(kids) >= 2 and not left)


@case(G_SWEEP, "a second `hybrid sweep` on a running sweep's `--out` (with `--resume`, and with "
      "`--overwrite`): refused, exit 2 (another sweep is writing), the first's rows untouched; then SIGTERM of "
      "the first: exit 143, its workers end (was: both ran every unit)",
      "scale/test_sweep_hardening.py::test_a_second_writer_of_the_same_out_is_refused, "
      "::test_sigterm_ends_a_sweep_and_its_workers")
def sweep_lock_and_sigterm(ctx: Ctx) -> tuple[str, bool]:
    out = ctx.tmp / "rows.jsonl"
    proc = ctx.start(ctx.argv(*SWEEP, "--workers", "1", "--out", out))
    kids = _workers(proc, 1)
    try:
        before = out.read_bytes() if out.exists() else None
        b = ctx.hybrid(*SWEEP, "--workers", "1", "--out", out, "--resume", timeout=60)
        c = ctx.hybrid(*SWEEP, "--workers", "1", "--out", out, "--overwrite", timeout=60)
        untouched = (out.read_bytes() if out.exists() else None) == before
        os.kill(proc.pid, signal.SIGTERM)
        a = ctx.finish(proc, 60)
        left = wait_gone(kids, 20.0)
    finally:
        kill_tree(proc.pid)
    ok = (_refused(b, "another sweep is writing") and _refused(c, "another sweep is writing") and untouched
          and a.rc == 143 and not a.traceback and not left and len(kids) >= 1)
    return ((f"--resume: {b.brief()}; --overwrite: {c.brief()}; rows untouched: {untouched}; "
            f"first after SIGTERM: {a.brief()}; its {len(kids)} children alive 20 s after: {len(left)}"), ok)


def _listening(pids: list[int]) -> dict[int, list[str]]:
    """pid -> the addresses of its listening TCP sockets (``/proc/net/tcp{,6}``)."""
    listen: dict[str, str] = {}
    for name in ("tcp", "tcp6"):
        try:
            with open(f"/proc/net/{name}", encoding="ascii") as f:
                next(f)
                for line in f:
                    parts = line.split()
                    if parts[3] == "0A":  # LISTEN
                        listen[parts[9]] = parts[1]
        except OSError:
            continue
    out: dict[int, list[str]] = {}
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            m = re.fullmatch(r"socket:\[(\d+)\]", target)
            if m and m.group(1) in listen:
                out.setdefault(pid, []).append(_addr(listen[m.group(1)]))
    return out


def _addr(hexaddr: str) -> str:
    host, port = hexaddr.split(":")
    if len(host) == 8:
        ip = ".".join(str(int(host[i:i + 2], 16)) for i in (6, 4, 2, 0))
    elif host == "0" * 32:
        ip = "[::]"
    elif host.startswith("0000000000000000FFFF0000"):
        h = host[24:]
        ip = "[::ffff:" + ".".join(str(int(h[i:i + 2], 16)) for i in (6, 4, 2, 0)) + "]"
    elif host == "00000000000000000000000001000000":
        ip = "[::1]"
    else:
        ip = f"[{host}]"
    return f"{ip}:{int(port, 16)}"


def _loopback(addr: str) -> bool:
    return addr.startswith(("127.", "[::ffff:127.", "[::1]"))


@case(G_SWEEP, "`hybrid sweep --executor ray` without --address: every socket its Ray (GCS, raylet, workers) "
      "listens on is on 127.0.0.1, with token auth (was: `*:PORT`, no auth); SIGTERM of the sweep: exit 143, no Ray "
      "process left (found here: the C handler ray.init puts on SIGTERM aborted the driver, exit 134; a SIGTERM "
      "during ray.init itself still does)",
      "scale/test_ray.py::test_local_ray_listens_on_loopback_only")
def sweep_ray_listen(ctx: Ctx) -> tuple[str, bool]:
    try:
        import ray  # noqa: F401
    except ImportError:
        return "ray not installed: skipped", False
    proc = ctx.start(ctx.argv("sweep", "--executor", "ray", "--instances", "tower:6", "--count", "2",
                              "--search-opt", "rollouts=100000000", "--time-limit", "40", "--workers", "1",
                              "--out", "ray.jsonl", "--quiet"))
    socks: dict[int, list[str]] = {}
    kinds: set[str] = set()
    auth = set()
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120 and running(proc):
            kids = descendants(proc.pid)
            cmds = {k: _cmdline(k) for k in kids}
            kinds = {n for c in cmds.values() for n in ("gcs_server", "raylet", "ray::execute")
                     if n in c}
            if {"gcs_server", "raylet", "ray::execute"} <= kinds:  # a unit runs: ray.init is over
                time.sleep(3.0)
                kids = descendants(proc.pid)
                socks = _listening([proc.pid, *kids])
                for k in kids:
                    if "gcs_server" in _cmdline(k):
                        try:
                            with open(f"/proc/{k}/environ", "rb") as f:
                                env = dict(e.split(b"=", 1) for e in f.read().split(b"\0") if b"=" in e)
                            auth.add(env.get(b"RAY_AUTH_MODE", b"").decode())
                        except OSError:
                            pass
                break
            time.sleep(0.3)
        ray_pids = descendants(proc.pid)
        os.kill(proc.pid, signal.SIGTERM)
        p = ctx.finish(proc, 60)
        left = wait_gone(ray_pids, 20.0)
    finally:
        kill_tree(proc.pid)
    addrs = sorted({a for v in socks.values() for a in v})
    bad = [a for a in addrs if not _loopback(a)]
    return ((f"Ray processes seen: {', '.join(sorted(kinds)) or 'none'}; {len(addrs)} listening sockets in "
            f"{len(socks)} processes, not on loopback: {bad or 'none'}; GCS RAY_AUTH_MODE="
            f"{','.join(sorted(auth)) or '?'}; sweep after SIGTERM: {p.brief()}; Ray processes alive 20 s after: "
            f"{len(left)}"),
            len(addrs) >= 3 and not bad and auth == {"token"} and p.rc == 143 and not left)


# ------------------------------------------------------------------ the validator

def _base_report(ctx: Ctx) -> tuple[dict | None, str]:
    """A real report of the 6-object tower, all three levels (made once per run)."""
    f = ctx.tmp.parent / "base-report.json"
    if not f.exists():
        p = ctx.hybrid("plan", TOWER, T6, "--scene", S6, "--seed", "0", "--json", f, "--quiet", timeout=180)
        if p.rc != 0 or not f.exists():
            return None, "could not plan tower-6: " + p.brief()
    return json.loads(f.read_text()), ""


def _validate(ctx: Ctx, doc: dict, *extra: str) -> Proc:
    f = ctx.write("r.json", json.dumps(doc))
    return ctx.hybrid("validate", TOWER, T6, f, *extra, timeout=90)


def _first(d: dict) -> str:
    return min(d["final_poses"])


_DEL = object()


def _set(doc: dict, path: list, value: object) -> None:
    d = doc
    for k in path[:-1]:
        d = d[k]
    if value is _DEL:
        del d[path[-1]]
    else:
        d[path[-1]] = value


def _jump(d: dict) -> None:
    """A resting object 0.5 m away for one slice, back the next."""
    held = d["path"]["held"]
    t = next(i for i in range(1, len(held) - 1) if held[i] is None and held[i - 1] is None and held[i + 1] is None)
    objs = d["path"]["objects"]
    name = next(n for n in sorted(d["final_poses"]) if n not in {h for h in held if h})
    start = objs["start"][objs["names"].index(name)]
    p = list(start)
    p[0] += 0.5
    objs["moves"] += [{"object": name, "rows": [t, t + 1], "poses": [p, start]}]
    objs["moves"].sort(key=lambda m: m["rows"][0])


def _empty_plan(d: dict) -> None:
    d["plan"] = []
    for lv in ("keyframes", "path"):
        d[lv] = None
        d["levels"][lv] = None
    d["levels_run"] = ["end"]


def _into_another(d: dict) -> None:
    del d["inputs"]
    a, b = sorted(d["final_poses"])[:2]
    d["final_poses"][a] = list(d["final_poses"][b])


# name -> (tamper, expected exit, words in the message); each from the list
TAMPERED: dict[str, tuple[Callable[[dict], None], int, tuple[str, ...]]] = {
    "a pose given as a string": (lambda d: _set(d, ["final_poses", _first(d)], "0 0 0 1 0 0 0"), 2, ("final_poses",)),
    "`final_poses` as a list": (lambda d: _set(d, ["final_poses"], list(d["final_poses"].values())), 2,
                                ("final_poses",)),
    "a pose as a dict": (lambda d: _set(d, ["final_poses", _first(d)], {"x": 0}), 2, ("final_poses",)),
    "`inputs` deleted and an object driven into another": (_into_another, 2, ("scene",)),
    "NaN in a path pose": (lambda d: d["path"]["objects"]["moves"][0]["poses"].__setitem__(0, [math.nan] * 7), 2,
                           ("path",)),
    "NaN in a level's `max_eq`": (lambda d: _set(d, ["levels", "path", "max_eq"], math.nan), 2, ("max_eq",)),
    "`path` deleted while `levels_run` includes it": (lambda d: _set(d, ["path"], _DEL), 2, ("path",)),
    "`path` null": (lambda d: _set(d, ["path"], None), 2, ("path",)),
    "`path` empty": (lambda d: _set(d, ["path"], {**d["path"], "q": [], "held": [], "t": None, "qd": None,
                                                  "qdd": None, "phase_steps": []}), 2, ("path",)),
    "`levels` deleted": (lambda d: _set(d, ["levels"], _DEL), 2, ("levels",)),
    "`feasible` deleted": (lambda d: _set(d, ["feasible"], _DEL), 2, ("feasible",)),
    "`schema` deleted": (lambda d: _set(d, ["schema"], _DEL), 2, ("schema",)),
    "`objective` deleted": (lambda d: _set(d, ["objective"], _DEL), 2, ("objective",)),
    "`keyframes` deleted": (lambda d: _set(d, ["keyframes"], _DEL), 2, ("keyframes",)),
    "an unknown object in `final_poses`": (lambda d: _set(d, ["final_poses", "ghost"], [0, 0, 1, 1, 0, 0, 0]), 2,
                                           ("ghost",)),
    "`levels.path.feasible` false, top-level `feasible` true": (
        lambda d: _set(d, ["levels", "path", "feasible"], False), 2, ("feasible",)),
    "an empty plan with a built tower's poses": (_empty_plan, 1, ("no action of the plan moves it",)),
    "a resting object that jumps 0.5 m for one slice": (_jump, 1, ("moves 500.0 mm while not held",)),
}


_CRASHED = {"a pose given as a string", "`final_poses` as a list", "a pose as a dict"}  # the tracebacks


def _validator_case(name: str) -> Callable[[Ctx], tuple[str, bool]]:
    tamper, code, words = TAMPERED[name]

    def fn(ctx: Ctx) -> tuple[str, bool]:
        base, why = _base_report(ctx)
        if base is None:
            return why, False
        doc = copy.deepcopy(base)
        tamper(doc)
        p = _validate(ctx, doc)
        text = (p.stderr + p.stdout).lower()
        seen = p.brief()
        if code == 1:  # the reason, not the "INVALID:" heading
            why = next((ln.strip() for ln in p.stdout.splitlines() if words[0] in ln), "")
            seen += " " + (why[:200] or "(reason not found)")
        return seen, p.rc == code and not p.traceback and all(w.lower() in text for w in words)

    return fn


@case(G_VAL, "the untampered report of tower-6 (all levels): valid, exit 0 (the baseline of the rows below)",
      "reliability/test_tampered_reports.py::report (fixture)")
def validate_untampered(ctx: Ctx) -> tuple[str, bool]:
    base, why = _base_report(ctx)
    if base is None:
        return why, False
    p = _validate(ctx, base)
    return p.brief(), p.rc == 0


for _name, (_t, _code, _w) in TAMPERED.items():
    _what = "refused: exit 2 naming the field" if _code == 2 else "invalid: exit 1 with the reason"
    CASES.append(Case("validate-" + re.sub(r"[^a-z0-9]+", "-", _name.lower()).strip("-"), G_VAL,
                      f"{_name}: {_what} (was: " + ("a traceback" if _name in _CRASHED else "accepted as valid")
                      + ")",
                      _validator_case(_name),
                      "reliability/test_tampered_reports.py::" + {
                          2: "test_without_inputs_the_geometry_is_not_skipped" if "inputs" in _name
                          else "test_a_tampered_report_is_refused_with_the_field",
                          1: "test_an_empty_plan_with_a_built_towers_poses_is_invalid" if "empty" in _name
                          else "test_a_resting_object_that_jumps_for_one_slice_is_invalid"}[_code]))


@case(G_VAL, "`inputs` deleted, object driven into another, `--scene` given: the geometry is checked, "
      "invalid (exit 1, interpenetrate)",
      "reliability/test_tampered_reports.py::test_without_inputs_the_geometry_is_not_skipped")
def validate_no_inputs_with_scene(ctx: Ctx) -> tuple[str, bool]:
    base, why = _base_report(ctx)
    if base is None:
        return why, False
    doc = copy.deepcopy(base)
    _into_another(doc)
    p = _validate(ctx, doc, "--scene", str(S6))
    why = next((ln.strip() for ln in p.stdout.splitlines() if "interpenetrate" in ln), "(reason not found)")
    return p.brief() + " " + why[:200], p.rc == 1 and "interpenetrate" in (p.stdout + p.stderr)


# ------------------------------------------------------------------ smaller

_COST_DOMAIN = """(define (domain roads)
  (:requirements :strips :typing :action-costs)
  (:types place)
  (:predicates (at ?x - place) (road ?x ?y - place))
  (:functions (total-cost) (load) - number)
  (:action go :parameters (?x ?y - place)
    :precondition (and (at ?x) (road ?x ?y))
    :effect (and (at ?y) (not (at ?x)) (increase (COST) 1))))
"""
_COST_PROBLEM = """(define (problem r) (:domain roads)
  (:objects a b - place)
  (:init (at a) (road a b) (= (total-cost) 0) (= (load) 0))
  (:goal (at b))
  (:metric SENSE (total-cost)))
"""


@case(G_SMALL, "`(increase (load) 1)` on a fluent that is not total-cost: exit 2 naming `load` and its line "
      "(was: taken as action costs)", "symbolic/test_pddl_features.py::test_increase_of_another_fluent_is_not_a_cost")
def increase_load(ctx: Ctx) -> tuple[str, bool]:
    d = ctx.write("domain.pddl", _COST_DOMAIN.replace("COST", "load"))
    prob = ctx.write("p.pddl", _COST_PROBLEM.replace("SENSE", "minimize"))
    p = ctx.hybrid("plan", d, prob, "--quiet", timeout=60)
    return p.brief(), _refused(p, "'load'", "domain.pddl:")


@case(G_SMALL, "`(:metric maximize (total-cost))`: exit 2, not supported (was: minimized)",
      "symbolic/test_pddl_features.py::test_maximize_total_cost_is_refused")
def metric_maximize(ctx: Ctx) -> tuple[str, bool]:
    d = ctx.write("domain.pddl", _COST_DOMAIN.replace("COST", "total-cost"))
    prob = ctx.write("p.pddl", _COST_PROBLEM.replace("SENSE", "maximize"))
    p = ctx.hybrid("plan", d, prob, "--quiet", timeout=60)
    return p.brief(), _refused(p, "maximize", "not supported")


@case(G_SMALL, "`bench komo --peer robotic` imports robotic in a fresh private directory (mkdtemp, 0700), "
      "not a fixed /tmp/hybrid-robotic (a stand-in `robotic` module records its cwd)",
      "bench/test_komo_peer.py::test_robotic_is_imported_from_a_private_fresh_directory")
def komo_peer_cwd(ctx: Ctx) -> tuple[str, bool]:
    fake = ctx.write("fake/robotic.py", "import os, stat\nd = os.getcwd()\n"
                     "open(os.environ['HYBRID_FAKE_RAI_LOG'], 'w').write(d + ' ' + oct(stat.S_IMODE(os.stat(d).st_mode)))\n"
                     "raise ImportError('a stand-in robotic')\n")
    log = ctx.tmp / "cwd.txt"
    env = dict(ctx.env)
    env["PYTHONPATH"] = os.pathsep.join([str(fake.parent), env.get("PYTHONPATH", "")])
    env["HYBRID_FAKE_RAI_LOG"] = str(log)
    sub = Ctx(ctx.tmp, ctx.timeout_scale, env)
    p = sub.hybrid("bench", "komo", "--objects", "1", "--repeats", "1", "--levels", "keyframes",
                   "--peer", "robotic", timeout=120)
    seen = log.read_text().split() if log.exists() else ["?", "?"]
    d = Path(seen[0])
    ok = (p.rc == 0 and d.name.startswith("hybrid-robotic-") and d != Path("/tmp/hybrid-robotic")
          and seen[1] == "0o700" and not d.exists())
    return (f"robotic imported with cwd {seen[0]} (mode {seen[1]}, removed at exit: {not d.exists()}); "
            + p.brief(), ok)


@case(G_SMALL, "a size of `[true, 0.2]`: exit 2 naming objects.c1.size[0] (was: radius 1.0)",
      "world/test_scene_limits.py::test_strict_types")
def size_bool(ctx: Ctx) -> tuple[str, bool]:
    return _scene_value_case(ctx, "{shape: cylinder, size: [true, 0.2], position: [-1.0, -0.99, 0.7]}",
                             "objects.c1.size[0]")


@case(G_SMALL, "`fixed: 'no'`: exit 2 naming objects.c1.fixed (was: false)",
      "world/test_scene_limits.py::test_strict_types")
def fixed_no(ctx: Ctx) -> tuple[str, bool]:
    return _scene_value_case(ctx, "{shape: cylinder, size: [0.05, 0.2], position: [-1.0, -0.99, 0.7], fixed: 'no'}",
                             "objects.c1.fixed")
