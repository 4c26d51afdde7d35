"""Sweep throughput: instances per minute with 1 and 2 workers, process pool and Ray.

On the paper's distribution (``tower:10-29``: 10-29 pieces) with a small MCTS
budget at ``levels=end``. Each configuration runs the same units into a fresh
rows file on a fresh executor, so process start-up (spawn + imports) is paid as
a real sweep pays it; Ray's own start-up (``ray.init``) is measured apart and
not in ``per_min``. ``diff_rows`` counts rows whose deterministic fields (plan, objective to
1e-9 relative, ...) differ from the first configuration's (0 expected). ``speedup`` is
relative to the same executor with one worker; ``busy`` is the units' summed
run time over the wall time (how many units ran at once, on average: near
``workers`` when cores are free, lower when the machine is shared);
``cpu_share`` is the units' CPU time over their run time (1 on free cores; 0.5
means each unit got half a core: contention, not the executor).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

DESCRIPTION = "sweep throughput (instances/min), 1 vs 2 workers, process pool vs Ray"
COLUMNS = ["executor", "workers", "units", "failed", "wall_s", "per_min", "speedup", "busy", "cpu_share",
           "startup_s", "per_min_incl_startup", "diff_rows", "first_error"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--instances", default="tower:10-29", help="instance spec (default tower:10-29)")
    p.add_argument("--count", type=int, default=8, help="instances (default 8)")
    p.add_argument("--rollouts", type=int, default=20, help="MCTS rollouts per run (default 20)")
    p.add_argument("--workers", default="1,2", help="worker counts (default 1,2)")
    p.add_argument("--keep", metavar="DIR", help="keep each configuration's rows file in DIR")
    p.add_argument("--executors", default="local,ray",
                   help="executors to compare (default local,ray; ray is skipped if missing)")


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    from hybrid.scale.executor import make_executor
    from hybrid.scale.instances import parse_instances
    from hybrid.scale.sweep import SweepConfig, build_units, run_sweep
    from hybrid.scale.units import rows_agree

    units = build_units(SweepConfig(
        instances=parse_instances([args.instances], args.count), strategies=["mcts"], seeds=[0],
        common_options=(f"rollouts={args.rollouts}",), levels="end"))
    kinds = [k.strip() for k in args.executors.split(",") if k.strip()]
    if "ray" in kinds:
        try:
            import ray  # noqa: F401
        except ImportError:
            kinds.remove("ray")
    rows: list[dict[str, Any]] = []
    reference: dict[str, dict[str, Any]] | None = None
    base: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-sweep-") as tmp:
        for kind in kinds:
            for w in (int(x) for x in args.workers.split(",")):
                out = Path(tmp) / f"{kind}-{w}.jsonl"
                with make_executor(kind, w) as ex:
                    res = run_sweep(units, ex, out)
                if args.keep:
                    import shutil

                    Path(args.keep).mkdir(parents=True, exist_ok=True)
                    shutil.copy(out, Path(args.keep) / out.name)
                got = {r["key"]: r for r in res.rows}
                if reference is None:
                    reference = got
                per_min = res.per_minute
                base.setdefault(kind, per_min)
                total = res.wall_s + res.startup_s
                rows.append({"executor": kind, "workers": w, "units": res.computed,
                             "failed": res.failed, "wall_s": res.wall_s, "per_min": per_min,
                             "speedup": per_min / base[kind] if base[kind] else None,
                             "busy": sum(float(r.get("wall_s") or 0.0) for r in res.rows)
                             / res.wall_s if res.wall_s else None,
                             "cpu_share": sum(float(r.get("cpu_s") or 0.0) for r in res.rows)
                             / max(1e-9, sum(float(r.get("wall_s") or 0.0) for r in res.rows)),
                             "startup_s": res.startup_s,
                             "per_min_incl_startup": 60.0 * res.computed / total if total else None,
                             "diff_rows": sum(k not in got or not rows_agree(got[k], v)
                                              for k, v in reference.items()),
                             "first_error": next((str(r.get("error"))[:60] for r in res.rows
                                                  if r.get("status") != "ok"), None)})
    return rows
