"""`hybrid bench lgp`: the method end to end on generated tower instances.

Three tables in one (column ``part``):

- ``optimality``: on small instances (3-6 objects, the paper's distribution),
  each strategy's best r - f within a time limit against the optimum of an
  exhaustive enumeration of every reachable end state (breadth-first over
  symbolic states, level 1 on each distinct structure). ``optimal`` is true
  within ``--tol``; the ``summary`` rows give the fraction per strategy.
- ``paper``: the paper's distribution (10 + rnd(20) objects), the paper's plain
  UCT (mean backup, c = 1.4) with a budget of rollouts (one level-1 call per
  rollout, ``prefixes=last``): best score, search time, level-1 time per end
  state; each instance with our psi and with the paper's (:data:`PAPER_PSI`),
  whose scores the paper reports.
- ``path``: the best tower of one instance through levels 2 and 3, then
  ``hybrid validate`` (fcl at 5x the path's time resolution, stability).

Scores compare r - f (the backend's tie-breaking action cost is added back).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import deque
from pathlib import Path
from typing import Any

DESCRIPTION = "LGP end to end: optimality vs exhaustive, the paper's distribution, a validated path"
COLUMNS = ["part", "instance", "objects", "strategy", "score", "optimum", "optimal", "time_s",
           "end_states", "level1_mean_s", "feasible", "valid", "detail"]
ROOT = Path(__file__).resolve().parents[2]
# the paper part runs each instance with our psi and with the paper's (no separation, no
# stability: appendix A as published), since the paper's scores (63 at 11 objects to 178 at
# 100) come from the latter: with separation most random full rollouts of 20+ objects are
# infeasible, and the best of 100 is then often a short one
PAPER_PSI = (("ours", None), ("paper's", {"separation": False, "stability": False}))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--parts", nargs="+", default=["optimality", "paper", "path"],
                        choices=["optimality", "paper", "path"])
    parser.add_argument("--small", type=int, nargs="+", default=[3, 4, 5],
                        help="object counts of the optimality instances (default 3 4 5)")
    parser.add_argument("--seeds", type=int, default=4, help="instances per small size")
    parser.add_argument("--strategies", nargs="+", default=["mcts", "best-first", "beam"])
    parser.add_argument("--time-limit", type=float, default=10.0, help="per strategy run (s)")
    parser.add_argument("--tol", type=float, default=1e-3, help="optimality tolerance on r - f")
    parser.add_argument("--paper-instances", type=int, default=5)
    parser.add_argument("--rollouts", type=int, default=100)
    parser.add_argument("--path-instance", default="tower-12-s0",
                        help="committed instance (pddl/tower/NAME.pddl) for the path part")


def _rf(res) -> float:
    return float(res.reward - res.cost)


def exhaustive(task, backend, limit: int = 200_000) -> tuple[float, int]:
    """Best r - f over every reachable candidate end state, and how many there were."""
    best, seen, n = float("-inf"), {task.init}, 0
    queue: deque[tuple[Any, tuple[int, ...]]] = deque([(task.init, ())])
    while queue:
        s, skel = queue.popleft()
        if task.is_goal(s):
            res = backend.end_state(list(skel))
            n += 1
            if res.feasible:
                best = max(best, _rf(res))
        for a in task.applicable(s):
            s2 = task.successor(s, a)
            if s2 not in seen:
                if len(seen) >= limit:
                    raise RuntimeError("state space too large for exhaustive enumeration")
                seen.add(s2)
                queue.append((s2, skel + (a,)))
    return best, n


def _instance(tmp: Path, n: int | None, seed: int):
    from hybrid.world.tower import generate_tower

    inst = generate_tower(n, seed)
    p, s = tmp / f"{inst.name}.pddl", tmp / f"{inst.name}.yaml"
    p.write_text(inst.pddl)
    s.write_text(inst.scene)
    return inst.name, p, s, len(inst.pieces)


def run(args: argparse.Namespace) -> list[dict]:
    import numpy as np

    import hybrid
    from hybrid.validation import validate

    domain = ROOT / "pddl/tower/domain.pddl"
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="hybrid-bench-lgp-") as td:
        tmp = Path(td)
        if "optimality" in args.parts:
            hits: dict[str, list[bool]] = {s: [] for s in args.strategies}
            for n in args.small:
                for seed in range(args.seeds):
                    name, p, s, k = _instance(tmp, n, seed)
                    pr = hybrid.load(domain, p, scene=s)
                    t0 = time.perf_counter()
                    opt, count = exhaustive(pr.task, pr.backend())
                    rows.append({"part": "optimality", "instance": name, "objects": k,
                                 "strategy": "exhaustive", "score": opt, "optimum": opt,
                                 "optimal": True, "time_s": time.perf_counter() - t0,
                                 "end_states": count})
                    for strat in args.strategies:
                        pr = hybrid.load(domain, p, scene=s)
                        t0 = time.perf_counter()
                        sol = hybrid.plan(pr, search=strat, seed=0, levels="end",
                                          time_limit=args.time_limit, max_evaluations=None)
                        score = _rf(sol.end) if sol.end is not None and sol.end.feasible else float("-inf")
                        ok = bool(score >= opt - args.tol)
                        hits[strat].append(ok)
                        rows.append({"part": "optimality", "instance": name, "objects": k,
                                     "strategy": strat, "score": score, "optimum": opt, "optimal": ok,
                                     "time_s": time.perf_counter() - t0,
                                     "end_states": sol.search.get("evaluated"),
                                     "detail": sol.stop_reason})
            for strat, h in hits.items():
                rows.append({"part": "summary", "strategy": strat, "instance": f"{len(h)} instances",
                             "score": float(np.mean(h)) if h else None,
                             "detail": "fraction optimal"})
        if "paper" in args.parts:
            for seed in range(args.paper_instances):
                name, p, s, k = _instance(tmp, None, 1000 + seed)
                for psi, options in PAPER_PSI:
                    pr = hybrid.load(domain, p, scene=s, objective_options=options)
                    be = pr.backend()
                    t0 = time.perf_counter()
                    sol = hybrid.plan(pr, search="mcts", levels="end", seed=seed, backend=be,
                                      search_options=[f"rollouts={args.rollouts}", "prefixes=last",
                                                      "backup=mean", "c=1.4"])  # the paper's UCT
                    st = be.stats()
                    solves = max(1, st.get("end_state_solves", 1))
                    rows.append({"part": "paper", "instance": name, "objects": k, "strategy": "mcts",
                                 "score": None if sol.end is None else _rf(sol.end),
                                 "time_s": time.perf_counter() - t0,
                                 "end_states": st.get("end_state_calls"),
                                 "level1_mean_s": st.get("end_state_time_s", 0.0) / solves,
                                 "feasible": sol.feasible,
                                 "detail": f"psi {psi}: {args.rollouts} rollouts, plan of {len(sol.plan or [])} "
                                           f"actions, {st.get('cache_hits', 0)} cache hits"})
        if "path" in args.parts:
            p = ROOT / "pddl/tower" / f"{args.path_instance}.pddl"
            s = ROOT / "geometry" / f"{args.path_instance}.yaml"
            for strat in args.strategies:
                pr = hybrid.load(domain, p, scene=s)
                t0 = time.perf_counter()
                sol = hybrid.plan(pr, search=strat, seed=0, levels="path")
                el = time.perf_counter() - t0
                v = validate(domain, p, sol.to_json(), scene=s, resolution=5)
                pth = sol.path
                rows.append({"part": "path", "instance": args.path_instance,
                             "objects": len(pr.scene.movable), "strategy": strat,
                             "score": sol.objective, "time_s": el, "feasible": sol.feasible,
                             "valid": v.valid,
                             "detail": (f"path {pth.time_s:.2f} s, {pth.steps_per_phase} steps/phase, "
                                        f"max|eq| {pth.max_eq:.1e}, max ineq {pth.max_ineq:.1e}"
                                        if pth is not None else "no path")
                             + ("" if v.valid else f"; {v.reasons[0]}")})
    return rows
