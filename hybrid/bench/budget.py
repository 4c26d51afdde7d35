"""`hybrid bench budget`: is ``--time-limit`` honored, and does a long MCTS run stay bounded?

Rows of kind ``time-limit``: ``hybrid plan`` on the bundled 25-object tower
(``pddl/tower/tower-25-s0.pddl``) with an unbounded rollout count, so only the
time limit stops it, for each of ``--limits`` (default 5, 10, 20 s), all levels.
``plan_s`` is the report's ``time_s`` (the ``hybrid.plan`` call, which the limit
bounds); ``overrun_s`` = plan_s - limit; ``within`` says whether the overrun is at
most 10% of the limit + 1 s. ``wall_s`` is the whole process (imports, parsing
and scene loading included, which the limit does not cover).

Row of kind ``long-mcts``: one MCTS run of ``--duration`` s (default 20; the
issue's 10-minute figure is ``--duration 600``) at ``--levels end`` in a child
process that reports its own peak RSS (``resource.getrusage``) and how many tree
nodes it generated, against the node cap (``--node-cap``, default the strategy's).
Each run is a fresh child process so one run's memory never counts for another.
"""

from __future__ import annotations

import argparse

DESCRIPTION = "time-limit overrun on tower-25 and peak memory of a long MCTS run"
COLUMNS = ["kind", "time_limit_s", "plan_s", "overrun_s", "allowed_s", "within", "wall_s",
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
    p.add_argument("--limits", type=float, nargs="*", default=[5.0, 10.0, 20.0], metavar="S",
                   help="time limits to try on tower-25 (default 5 10 20; none to skip)")
    p.add_argument("--duration", type=float, default=20.0, metavar="S",
                   help="length of the long MCTS run (default 20; 0 to skip)")
    p.add_argument("--node-cap", default="default", metavar="N",
                   help="MCTS node cap for the long run (default: the strategy's)")
    p.add_argument("--problem", default="tower-25-s0", metavar="NAME",
                   help="bundled instance (pddl/tower/NAME.pddl, geometry/NAME.yaml)")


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
    if any(not t > 0 for t in args.limits) or args.duration < 0:
        raise InputError("time limits must be > 0 and --duration >= 0", field="--limits")
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-budget-") as tmp:
        for limit in args.limits:
            out = Path(tmp) / f"r{limit:g}.json"
            cmd = [sys.executable, "-m", "hybrid", "plan", str(dom), str(prob), "--scene", str(scene),
                   "--search-opt", "rollouts=1000000000", "--time-limit", f"{limit:g}",
                   "--json", str(out), "--quiet"]
            t0 = time.perf_counter()
            r = subprocess.run(cmd, check=False, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            row = {"kind": "time-limit", "time_limit_s": limit, "wall_s": wall,
                   "allowed_s": 0.1 * limit + 1.0}
            if not out.exists():
                row["stop_reason"] = f"no report (exit {r.returncode}): {r.stderr.strip()[-200:]}"
                rows.append(row)
                continue
            doc = json.loads(out.read_text())
            s = doc.get("search", {})
            row.update(plan_s=doc["time_s"], overrun_s=doc["time_s"] - limit,
                       within=doc["time_s"] - limit <= 0.1 * limit + 1.0,
                       stop_reason=doc["stop_reason"], interrupted_in=s.get("interrupted_in"),
                       feasible=doc["feasible"], objective=doc["objective"],
                       evaluated=s.get("evaluated"), generated=s.get("generated"),
                       node_cap=(s.get("options") or {}).get("node_cap"))
            rows.append(row)
    if args.duration > 0:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", _LONG, str(dom), str(prob), str(scene),
                            f"{args.duration:g}", str(args.node_cap)],
                           check=False, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        row = {"kind": "long-mcts", "time_limit_s": args.duration, "wall_s": wall}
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
