"""Motion that executes: each instance planned with each strategy, each report validated.

Every run is a fresh ``hybrid plan ... --levels path --time-limit S --json`` process
(start-up, loading and writing included, as a user runs it), then ``hybrid.validate``
on its report: the symbolic plan by unified-planning, the final configuration, and
the path with every robot link, link pairs and the held object at 5x its time
resolution. Rows: one per run. After them, a summary per strategy and size bin:
the validated share, the median time to a validated path (the run's wall time when
its path validated; search uses its share of the limit first), the median time
levels 2/3 took in those runs (``motion_s``: keyframes and paths of every candidate
tried), the median r - f of the executed towers and how far it is
from the best end state the same run's search found.

Instances are generated fresh (``--instance-seed``): report the seeds you used and
never tune on them. The paper reports r - f from 63 at 11 objects to 178 at 100
with its psi (no separation, no stability terms, which ours adds).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

DESCRIPTION = "validated full paths on unseen towers, per strategy (subprocess runs, --time-limit each)"
COLUMNS = ["instance", "objects", "robot", "strategy", "seed", "objective", "search_best", "path_feasible", "validated",
           "time_to_path_s", "search_s", "motion_s", "wall_s", "first_reason"]
BINS = ((10, 14), (15, 19), (20, 24), (25, 29), (30, 1000))
# unified-planning's walkers memoize in its global environment: one validation at a time
_VALIDATE = threading.Lock()


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--instances", default="tower:10-29",
                   help="instance spec as for `hybrid sweep` (default tower:10-29, the paper's distribution)")
    p.add_argument("--count", type=int, default=30, help="instances (default 30)")
    p.add_argument("--instance-seed", type=int, default=0, help="first generator seed (default 0)")
    p.add_argument("--strategies", default="mcts,best-first,beam", help="comma-separated (default all three)")
    p.add_argument("--seed", type=int, default=0, help="planner seed (default 0)")
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds per run (default 60)")
    p.add_argument("--workers", type=int, default=1,
                   help="runs at once (default 1; each run is single-threaded)")
    p.add_argument("--search-opt", action="append", default=[], metavar="K=V",
                   help="passed to every run as --search-opt (repeatable)")
    p.add_argument("--patience", type=float, metavar="S",
                   help="passed to every run as --patience (default: hybrid plan's own; 0: search "
                        "for its whole share)")
    p.add_argument("--keep", metavar="DIR", help="keep the instances and reports in DIR")
    p.add_argument("--robot", default="default", metavar="NAME[,NAME]",
                   help="robots to run every instance with, side by side (default: default, the scene's own; "
                        "panda: a Panda on the default robot's planar base and lift, as in "
                        "geometry/panda-tower-6-s0.yaml; any other value replaces the scene's robot entry)")
    p.add_argument("--cases", metavar="DIR",
                   help="also run every DOMAIN/PROBLEM/SCENE triple found under DIR (e.g. ../shared/cases)")


def _cases(root: Path) -> list[tuple[str, str, str, str]]:
    """(name, domain, problem, scene) for every problem with a scene beside it."""
    out = []
    for scene in sorted(root.rglob("*.yaml")):
        stem = scene.stem
        prob = scene.with_suffix(".pddl")
        if not prob.exists():  # a scene variant (sort-6-big.yaml) of a problem (sort-6.pddl)
            cands = [p for p in scene.parent.glob("*.pddl") if stem.startswith(p.stem) and "domain" not in p.stem]
            if not cands:
                continue
            prob = max(cands, key=lambda p: len(p.stem))
        text = prob.read_text(errors="replace").lower()
        doms = [d for d in sorted(scene.parent.glob("domain*.pddl"))
                if (dn := _domain_name(d)) and f"(:domain {dn.lower()})" in text]
        # several files declare the same domain: the one whose suffix names the problem
        # (domain-colors.pddl for sort-6-colors), else the plain domain.pddl
        named = [d for d in doms if d.stem != "domain" and d.stem.split("-", 1)[-1] in stem]
        plain = [d for d in doms if d.stem == "domain"]
        dom = next((d for d in dict.fromkeys(named + plain + doms) if _reads(d, prob)), None)
        if dom is not None:
            out.append((f"{scene.parent.name}/{stem}", str(dom), str(prob), str(scene)))
    return out


def _reads(domain: Path, problem: Path) -> bool:
    from hybrid.errors import HybridError
    from hybrid.symbolic import load_task

    try:
        load_task(domain, problem)
    except HybridError:
        return False
    return True


def _domain_name(p: Path) -> str | None:
    import re

    m = re.search(r"\(domain\s+([^\s)]+)\)", p.read_text(errors="replace"), re.IGNORECASE)
    return m.group(1) if m else None


ROOT = Path(__file__).resolve().parents[2]


def robot_entry(name: str) -> Any:
    """The scene's ``robot:`` value for a ``--robot`` name: ``panda`` is the mobile
    Panda of the bundled tower demos (their robot entry, so the benchmark runs what the
    demos run), anything else is used as written (a robot name or file)."""
    import yaml

    if name == "panda":
        return yaml.safe_load((ROOT / "geometry" / "panda-tower-6-s0.yaml").read_text())["robot"]
    return name


def with_robot(scene: str, robot: str, out_dir: Path) -> str:
    """A copy of ``scene`` with its robot replaced (``default``: the scene itself)."""
    import yaml

    if robot == "default":
        return scene
    data = yaml.safe_load(Path(scene).read_text())
    data["robot"] = robot_entry(robot)
    out = out_dir / f"{Path(scene).stem}-{robot.replace('/', '_')}.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False, width=200))
    return str(out)


def _run_one(unit: dict[str, Any], args: argparse.Namespace, out_dir: Path) -> dict[str, Any]:
    from hybrid.validation import validate

    report = out_dir / f"{unit['instance'].replace('/', '_')}-{unit['robot']}-{unit['strategy']}.json"
    cmd = [sys.executable, "-m", "hybrid", "plan", unit["domain"], unit["problem"], "--scene", unit["scene"],
           "--search", unit["strategy"], "--levels", "path", "--time-limit", str(args.time_limit),
           "--seed", str(args.seed), "--json", str(report), "--quiet"]
    for opt in args.search_opt:
        cmd += ["--search-opt", opt]
    if args.patience is not None:
        cmd += ["--patience", str(args.patience)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})
    wall = time.perf_counter() - t0
    row: dict[str, Any] = {"instance": unit["instance"], "objects": unit["objects"], "robot": unit["robot"],
                           "strategy": unit["strategy"],
                           "seed": args.seed, "wall_s": round(wall, 2), "rc": proc.returncode}
    if not report.exists():
        row.update(objective=None, path_feasible=False, validated=False, time_to_path_s=None,
                   first_reason=(proc.stderr.strip().splitlines() or ["no report"])[-1][:120])
        return row
    doc = json.loads(report.read_text())
    path = (doc.get("levels") or {}).get("path") or {}
    try:
        with _VALIDATE:
            check = validate(unit["domain"], unit["problem"], doc, scene=unit["scene"])
    except Exception as exc:  # noqa: BLE001  (a crashing validator is a failed row, not a lost benchmark)
        row.update(objective=doc.get("objective"), path_feasible=bool(path.get("feasible")), validated=False,
                   time_to_path_s=None, first_reason=f"validator error: {exc!r}"[:120])
        return row
    search_s = float((doc.get("search") or {}).get("time_s") or 0.0)
    row.update(search_s=round(search_s, 2), motion_s=round(max(0.0, float(doc.get("time_s") or 0.0) - search_s), 2))
    row.update(objective=doc.get("objective"), search_best=(doc.get("search") or {}).get("best_score"),
               path_feasible=bool(path.get("feasible")), validated=bool(check.valid),
               time_to_path_s=round(wall, 2) if check.valid else None,
               first_reason="" if check.valid else (check.reasons[0][:120] if check.reasons else ""))
    return row


def _summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per robot (in the order given) and strategy, by size bin and overall."""
    out = []
    for robot in dict.fromkeys(r.get("robot", "default") for r in rows):
        out += [{"robot": robot, **s} for s in _summary_one([r for r in rows if r.get("robot", "default") == robot])]
    return out


def robot_ratio(rows: list[dict[str, Any]]) -> list[str]:
    """Per robot other than the first: its validated runs against the first's on the
    same instances and strategies (the issue's target: >= 90%)."""
    robots = list(dict.fromkeys(r.get("robot", "default") for r in rows))
    out = []
    for rb in robots[1:]:
        a = sum(bool(r["validated"]) for r in rows if r.get("robot") == robots[0])
        b = sum(bool(r["validated"]) for r in rows if r.get("robot") == rb)
        out.append(f"{rb}: {b} validated paths, {robots[0]}: {a}"
                   + (f" ({100.0 * b / a:.0f}%)" if a else ""))
    return out


def _summary_one(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    strategies = sorted({r["strategy"] for r in rows})
    for st in strategies:
        for lo, hi in BINS:
            rs = [r for r in rows if r["strategy"] == st and r["objects"] is not None and lo <= r["objects"] <= hi]
            if not rs:
                continue
            ok = [r for r in rs if r["validated"]]
            gap = [1.0 - r["objective"] / r["search_best"] for r in ok
                   if r.get("search_best") and r["search_best"] > 0 and r["objective"] is not None]
            out.append({"strategy": st, "objects": f"{lo}-{hi}" if hi < 1000 else f">={lo}",
                        "runs": len(rs), "validated": len(ok), "share": round(len(ok) / len(rs), 3),
                        "median_time_to_path_s": float(np.median([r["time_to_path_s"] for r in ok])) if ok else None,
                        "median_motion_s": float(np.median([r["motion_s"] for r in ok])) if ok else None,
                        "median_executed_r_f": float(np.median([r["objective"] for r in ok])) if ok else None,
                        "max_gap_to_search_best": round(max(gap), 4) if gap else None})
        rs = [r for r in rows if r["strategy"] == st]
        ok = [r for r in rs if r["validated"]]
        out.append({"strategy": st, "objects": "all", "runs": len(rs), "validated": len(ok),
                    "share": round(len(ok) / len(rs), 3) if rs else None,
                    "median_time_to_path_s": float(np.median([r["time_to_path_s"] for r in ok])) if ok else None,
                    "median_motion_s": float(np.median([r["motion_s"] for r in ok])) if ok else None,
                    "median_executed_r_f": float(np.median([r["objective"] for r in ok if r["objective"] is not None]))
                    if ok else None, "max_gap_to_search_best": None})
    return out


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    from hybrid.bench import format_table
    from hybrid.scale.instances import parse_instances

    strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
    robots = [s.strip() for s in getattr(args, "robot", "default").split(",") if s.strip()] or ["default"]
    keep = Path(args.keep) if args.keep else None
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-motion-") as tmp:
        out_dir = keep or Path(tmp)
        out_dir.mkdir(parents=True, exist_ok=True)
        units = []
        if args.count > 0 and args.instances:
            for spec in parse_instances([args.instances], args.count, args.instance_seed):
                dom, prob, scene = spec.materialize(out_dir)
                for rb in robots:
                    sc = scene if scene is None else with_robot(scene, rb, out_dir)
                    for st in strategies:
                        units.append({"instance": spec.name, "objects": spec.objects, "robot": rb, "strategy": st,
                                      "domain": dom, "problem": prob, "scene": sc})
        if args.cases:
            for name, dom, prob, scene in _cases(Path(args.cases)):
                for rb in robots:
                    for st in strategies:
                        units.append({"instance": name, "objects": None, "robot": rb, "strategy": st,
                                      "domain": dom, "problem": prob, "scene": with_robot(scene, rb, out_dir)})
        with ThreadPoolExecutor(max_workers=max(1, args.workers)) as pool:
            rows = list(pool.map(lambda u: _run_one(u, args, out_dir), units))
    summary = _summary([r for r in rows if r["objects"] is not None])
    if summary:
        print(format_table(summary))
        for line in robot_ratio([r for r in rows if r["objects"] is not None]):
            print(line)
        print()
    return rows
