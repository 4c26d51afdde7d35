"""`hybrid plan DOMAIN PROBLEM [--scene FILE] ...`: search + levels 1-3, report.

Exit codes: 0 a feasible plan; 1 no feasible plan within the budget (the report
is still written, with what was tried); 2 bad input; 130 interrupted (Ctrl-C /
SIGINT: the search stops with its best so far, the remaining levels are skipped,
the report is written with ``stop_reason: interrupted``).
"""

from __future__ import annotations

import argparse
import sys
import time

EXAMPLES = """examples:
  hybrid plan pddl/tower/domain.pddl pddl/tower/tower-12-s0.pddl \\
      --scene geometry/tower-12-s0.yaml --json out/report.json --rerun out/tower.rrd
  hybrid plan pddl/tower/domain.pddl pddl/tower/tower-6-s0.pddl --scene geometry/tower-6-s0.yaml \\
      --search beam --search-opt width=8 --levels keyframes
  hybrid plan pddl/blocksworld/domain.pddl pddl/blocksworld/blocks-4.pddl   # plain PDDL
"""


def _kv(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected key=value, got '{text}'")
    k, _, v = text.partition("=")
    return k.strip(), v.strip()


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan: search, end state, keyframes, path",
                       description="Search over action sequences informed by level-1 end-state "
                                   "optimization, then keyframes and the full path.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("domain", help="PDDL domain file")
    p.add_argument("problem", help="PDDL problem file")
    p.add_argument("--scene", metavar="FILE", help="scene file (geometry); without it: plain PDDL")
    p.add_argument("--objective", metavar="NAME", help="objective plugin (default: tower)")
    p.add_argument("--objective-opt", metavar="K=V", action="append", type=_kv, default=[],
                   help="objective option, repeatable")
    p.add_argument("--search", metavar="NAME",
                   help="search strategy plugin (default: mcts with a scene, best-first without)")
    p.add_argument("--search-opt", metavar="K=V", action="append", default=[],
                   help="strategy option, repeatable (e.g. rollouts=200)")
    p.add_argument("--levels", choices=("end", "keyframes", "path"), default="path",
                   help="the last level to run (default: path)")
    p.add_argument("--top-k", type=int, default=5, metavar="K",
                   help="candidates refined by levels 2/3 before giving up (default 5)")
    p.add_argument("--time-limit", type=float, metavar="S", help="wall-clock budget in seconds")
    p.add_argument("--max-evaluations", type=int, metavar="N",
                   help="level-1 evaluations search may spend (default with a scene and no "
                        "time limit: 2000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", metavar="OUT", help="write the JSON report here")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--rerun", metavar="OUT.rrd", help="write a rerun recording")
    g.add_argument("--rerun-spawn", action="store_true", help="stream to a spawned rerun viewer")
    p.add_argument("--png", metavar="FILE", help="draw the final configuration")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hybrid.api import load, plan
    from hybrid.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK
    from hybrid.io import atomic_write_json, check_writable

    for opt in ("json", "rerun", "png"):
        if getattr(args, opt):
            check_writable(getattr(args, opt), f"--{opt}")
    problem = load(args.domain, args.problem, scene=args.scene, objective=args.objective,
                   objective_options=dict(args.objective_opt))
    observers = []
    logger = None
    backend = None
    if args.rerun or args.rerun_spawn:
        from hybrid.viz.rerun_log import RerunLogger

        logger = RerunLogger(args.rerun, spawn=args.rerun_spawn, recording_id=f"hybrid-seed{args.seed}")
        if problem.scene is not None:
            logger.log_scene(problem.scene)
        observers.append(_named(logger, problem.task))
        from hybrid.viz.rerun_log import ObservedBackend

        backend = ObservedBackend(problem.backend(), logger, problem.task)
    progress = None
    if not args.quiet and sys.stderr.isatty():
        from hybrid.cli.progress import SearchProgress

        progress = SearchProgress(time_limit=args.time_limit)
        observers.append(progress)
    interrupted = False
    # --time-limit counts from the start of the command: reading and grounding the
    # problem (and importing unified-planning) are inside it
    time_limit = args.time_limit
    started = getattr(args, "started_at", None)
    if time_limit is not None and time_limit > 0 and started is not None:
        time_limit = max(time_limit - (time.perf_counter() - started), 1e-3)
    try:
        solution = plan(problem, search=args.search, search_options=args.search_opt, seed=args.seed,
                        time_limit=time_limit, levels=args.levels, top_k=args.top_k,
                        max_evaluations=args.max_evaluations,
                        observers=observers, backend=backend)
    except KeyboardInterrupt:
        interrupted = True
        solution = None
    finally:
        if progress is not None:
            progress.close()
    if solution is None:  # interrupted outside search and levels (plan() keeps the best there)
        from hybrid.report import Solution

        solution = Solution(plan=[], skeleton=[], levels_run=(), seed=args.seed,
                            stop_reason="interrupted")
    if solution.stop_reason == "interrupted":
        interrupted = True
        print("hybrid plan: interrupted; reporting the best found so far", file=sys.stderr)
    if time_limit != args.time_limit:
        solution.inputs["time_limit"] = args.time_limit
        solution.inputs["time_limit_left_after_loading"] = time_limit
    solution.command = ["hybrid", *sys.argv[1:]] if sys.argv and "hybrid" in sys.argv[0] else []
    if logger is not None:
        logger.log_solution(solution)
        logger.close()
    doc = solution.to_json()
    if not problem.geometric and doc["feasible"] and not interrupted:
        doc["validation"] = _validate_plain(problem.task, solution.skeleton)
        if doc["validation"]["valid"] is False:
            doc["feasible"] = False
    if args.json:
        atomic_write_json(args.json, doc)
    if args.png:
        from hybrid.viz.render import render_report

        render_report(doc, problem.scene, args.png)
    print(summary(doc))
    if interrupted:
        return EXIT_INTERRUPTED
    return EXIT_OK if doc["feasible"] else EXIT_FAILED


def _validate_plain(task, skeleton) -> dict:
    """A plain-PDDL plan checked by unified-planning's sequential plan validator (an
    implementation independent of our grounder), where unified-planning can
    represent the problem: it has no derived predicates."""
    validator = "unified-planning sequential_plan_validator"
    if "derived predicates" in getattr(task, "features", ()):
        return {"validator": None, "valid": None,
                "reason": "not validated: unified-planning has no derived predicates"}
    from hybrid.search.pddl import validate_plan

    v = validate_plan(task, skeleton)
    return {"validator": validator, "valid": bool(v.valid), "reason": v.reason}


class _named:
    """Adds PDDL action names to search events for loggers that show them."""

    def __init__(self, inner, task):
        self.inner, self.task = inner, task

    def __call__(self, event):
        skel = getattr(event, "skeleton", None)
        if skel is not None and not isinstance(event, dict):
            d = event.as_dict() if hasattr(event, "as_dict") else dict(vars(event))
            d["kind"] = event.kind
            d["actions"] = [self.task.action_name(a) for a in skel]
            event = d
        self.inner(event)


def summary(doc: dict) -> str:
    lines = []
    plan = doc.get("plan") or []
    lines.append(f"plan ({len(plan)} actions):")
    lines += [f"  {i + 1:3d}. {a}" for i, a in enumerate(plan)]
    if doc.get("objective") is not None:
        lines.append(f"objective: {doc['objective']:.4f}"
                     + (f"  (reward {doc['reward']:.4f})" if doc.get("reward") is not None else ""))
    for lv in ("end", "keyframes", "path"):
        r = doc["levels"].get(lv)
        if r is None:
            continue
        flag = "feasible" if r["feasible"] else "INFEASIBLE"
        lines.append(f"{lv:>10}: {flag:10}  cost {r['cost']:.4g}  max|eq| {r['max_eq']:.2e}  "
                     f"max ineq {r['max_ineq']:.2e}  {r['time_s']:.3f} s"
                     + (f"  ({r['status']})" if r.get("status") and not r["feasible"] else ""))
    s = doc.get("search", {})
    lines.append(f"search: {s.get('strategy')}  evaluated {s.get('evaluated')}  "
                 f"expanded {s.get('expanded')}  stop: {s.get('stop_reason')}  "
                 f"total {doc['time_s']:.2f} s")
    why = s.get("no_plan_reason") or (
        "the search space is exhausted: no plan reaches the goal"
        if not plan and s.get("stop_reason") == "exhausted" else None)
    val = doc.get("validation")
    if val is not None:
        lines.append(f"validation: {'VALID' if val['valid'] else 'INVALID'} "
                     f"({val['validator']})" + (f": {val['reason']}" if val["reason"] else "")
                     if val["validator"] else f"validation: {val['reason']}")
    lines.append("FEASIBLE" if doc["feasible"] else
                 "no feasible plan within budget" + (f" ({why})" if why else ""))
    return "\n".join(lines)
