"""`hybrid bench budget`: is ``--time-limit`` honored, and does a long MCTS run stay bounded?

Rows of kind ``time-limit``: ``hybrid plan`` with an unbounded rollout count, so
only the time limit stops it, all levels, for each of ``--limits`` (default 2, 5,
15 s) on the bundled 25-object tower (``pddl/tower/tower-25-s0.pddl``) and for
each of ``--big-limits`` (default 10 s) on a generated ``--big-objects``-piece
tower (default 60: ``hybrid generate tower --objects 60`` with the first seed
whose pieces fit the side table, 2 for 60: seeds 0 and 1 do not). The limit counts from the process's start
and covers loading and writing, so the measure is ``wall_s``, the whole process
as the user's shell sees it; ``overrun_s`` = wall_s - limit and ``within`` says
whether the overrun is at most 10% of the limit + 1 s (``allowed_s``).
``plan_s`` is the report's ``time_s`` (the ``hybrid.plan`` call alone: what was
left of the budget after loading, less the reserve for writing).

Row of kind ``long-mcts``: one MCTS run of ``--duration`` s (default 20; the
issue's 10-minute figure is ``--duration 600``) at ``--levels end`` in a child
process that reports its own peak RSS (``resource.getrusage``) and how many tree
nodes it generated, against the node cap (``--node-cap``, default the strategy's).
Each run is a fresh child process so one run's memory never counts for another.
"""

from __future__ import annotations

import argparse

DESCRIPTION = "time-limit overrun on tower-25 and peak memory of a long MCTS run"
COLUMNS = ["kind", "instance", "time_limit_s", "plan_s", "overrun_s", "allowed_s", "within", "wall_s",
           "stop_reason", "interrupted_in", "feasible", "objective", "evaluated",
           "generated", "node_cap", "rss_after_load_mb", "peak_rss_mb"]

_LONG = r"""
import json, resource, sys, time
import hybrid
dom, prob, scene, dur, cap = sys.argv[1:6]
opts = ["rollouts=1000000000"] + ([f"node_cap={cap}"] if cap != "default" else [])
p = hybrid.load(dom, prob, scene=scene)
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
sol = hybrid.plan(p, search="mcts", search_options=opts, time_limit=float(dur), levels="end")
print(json.dumps({"plan_s": sol.time_s, "stop_reason": sol.stop_reason, "feasible": sol.feasible,
                  "objective": sol.objective, "evaluated": sol.search.get("evaluated"),
                  "generated": sol.search.get("generated"),
                  "node_cap": sol.search.get("options", {}).get("node_cap"),
                  "rss_after_load_kb": rss0,
                  "peak_rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--limits", type=float, nargs="*", default=[2.0, 5.0, 15.0], metavar="S",
                   help="time limits to try on --problem (default 2 5 15; none to skip)")
    p.add_argument("--big-limits", type=float, nargs="*", default=[10.0], metavar="S",
                   help="time limits to try on the generated big tower (default 10; none to skip)")
    p.add_argument("--big-objects", type=int, default=60, metavar="N",
                   help="pieces of the generated big tower (default 60)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S",
                   help="length of the long MCTS run (default 20; 0 to skip)")
    p.add_argument("--node-cap", default="default", metavar="N",
                   help="MCTS node cap for the long run (default: the strategy's)")
    p.add_argument("--problem", default="tower-25-s0", metavar="NAME",
                   help="bundled instance (pddl/tower/NAME.pddl, geometry/NAME.yaml)")


def _time_limit_row(name: str, dom, prob, scene, limit: float, tmp) -> dict:  # type: ignore[no-untyped-def]
    """One ``hybrid plan --time-limit`` process, timed from before its start to its exit."""
    import json
    import subprocess
    import sys
    import time
    from pathlib import Path

    out = Path(tmp) / f"{name}-{limit:g}.json"
    cmd = [sys.executable, "-m", "hybrid", "plan", str(dom), str(prob), "--scene", str(scene),
           "--search-opt", "rollouts=1000000000", "--time-limit", f"{limit:g}",
           "--json", str(out), "--quiet"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, check=False, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    allowed = 0.1 * limit + 1.0
    row = {"kind": "time-limit", "instance": name, "time_limit_s": limit, "wall_s": wall,
           "allowed_s": allowed, "overrun_s": wall - limit, "within": wall - limit <= allowed}
    if not out.exists():
        row["stop_reason"] = f"no report (exit {r.returncode}): {r.stderr.strip()[-200:]}"
        return row
    doc = json.loads(out.read_text())
    s = doc.get("search", {})
    row.update(plan_s=doc["time_s"], stop_reason=doc["stop_reason"],
               interrupted_in=s.get("interrupted_in"), feasible=doc["feasible"],
               objective=doc["objective"], evaluated=s.get("evaluated"),
               generated=s.get("generated"), node_cap=(s.get("options") or {}).get("node_cap"))
    return row


def run(args: argparse.Namespace) -> list[dict]:
    import json
    import subprocess
    import sys
    import tempfile
    import time
    from pathlib import Path

    from hybrid.errors import InputError

    root = Path(__file__).resolve().parents[2]
    dom = root / "pddl" / "tower" / "domain.pddl"
    prob = root / "pddl" / "tower" / f"{args.problem}.pddl"
    scene = root / "geometry" / f"{args.problem}.yaml"
    if not prob.exists() or not scene.exists():
        raise InputError(f"no bundled instance '{args.problem}'", file=prob, field="--problem")
    if any(not t > 0 for t in [*args.limits, *args.big_limits]) or args.duration < 0:
        raise InputError("time limits must be > 0 and --duration >= 0", field="--limits")
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-budget-") as tmp:
        for limit in args.limits:
            rows.append(_time_limit_row(args.problem, dom, prob, scene, limit, tmp))
        if args.big_limits:
            from hybrid.world.tower import generate_tower

            inst = None
            for seed in range(20):  # the first seed whose pieces fit the side table
                try:
                    inst = generate_tower(args.big_objects, seed, 0.0)
                    break
                except InputError:
                    continue
            if inst is None:
                raise InputError(f"no seed in 0-19 lays out {args.big_objects} pieces",
                                 field="--big-objects")
            bp, bs = Path(tmp) / f"{inst.name}.pddl", Path(tmp) / f"{inst.name}.yaml"
            bp.write_text(inst.pddl)
            bs.write_text(inst.scene)
            for limit in args.big_limits:
                rows.append(_time_limit_row(inst.name, dom, bp, bs, limit, tmp))
    if args.duration > 0:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", _LONG, str(dom), str(prob), str(scene),
                            f"{args.duration:g}", str(args.node_cap)],
                           check=False, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        row = {"kind": "long-mcts", "instance": args.problem, "time_limit_s": args.duration,
               "wall_s": wall}
        try:
            d = json.loads(r.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            row["stop_reason"] = f"failed (exit {r.returncode}): {r.stderr.strip()[-200:]}"
        else:
            row.update(plan_s=d["plan_s"], overrun_s=d["plan_s"] - args.duration,
                       allowed_s=0.1 * args.duration + 1.0,
                       within=d["plan_s"] - args.duration <= 0.1 * args.duration + 1.0,
                       stop_reason=d["stop_reason"], feasible=d["feasible"],
                       objective=d["objective"], evaluated=d["evaluated"],
                       generated=d["generated"], node_cap=d["node_cap"],
                       peak_rss_mb=d["peak_rss_kb"] / 1024.0,
                       rss_after_load_mb=d["rss_after_load_kb"] / 1024.0)
        rows.append(row)
    return rows
