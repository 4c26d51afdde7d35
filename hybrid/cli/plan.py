"""`hybrid plan DOMAIN PROBLEM [--scene FILE] ...`: search + levels 1-3, report.

Exit codes: 0 a feasible plan; 1 no feasible plan within the budget (the report
is still written, with what was tried); 2 bad input, or an output that could not
be written (the message says which and where); 130 / 143 interrupted by SIGINT
(Ctrl-C) / SIGTERM (``timeout``, systemd, schedulers): the search stops with its
best so far, the remaining levels are skipped, the report is written with
``stop_reason: interrupted`` (and ``search.signal``); a signal while loading still
writes a report, with ``search.interrupted_in: loading``; a second signal while
the report is written waits for it.

``--time-limit S`` counts from the process's start and covers loading and
writing: planning gets what is left after loading, less a small reserve for the
writing, so the whole process takes about S (``hybrid bench budget`` checks it).

Outputs: ``--json``, ``--rerun`` and ``--png`` must differ from each other and
from the inputs (checked before anything runs, exit 2); a value ending in ``/``
is a directory that gets ``PROBLEM.json`` / ``.rrd`` / ``.png``; each is written
to a temporary file and renamed, so an existing file is replaced only by a
complete one.
"""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import contextmanager
from pathlib import Path

EXAMPLES = """examples:
  hybrid plan pddl/tower/domain.pddl pddl/tower/tower-12-s0.pddl \\
      --scene geometry/tower-12-s0.yaml --time-limit 30 --json out/report.json --rerun out/tower.rrd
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
    p.add_argument("--patience", type=float, metavar="S",
                   help="stop search once its best has not improved for S seconds (default with a "
                        "scene, a time limit and levels 2/3: max(10, 0.15 x the limit), except for "
                        "beam; 0: search for its whole share)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--max-objects", type=int, metavar="N",
                   help="refuse problems with more objects, before parsing (default 1000, "
                        "or $HYBRID_MAX_OBJECTS)")
    p.add_argument("--json", metavar="OUT", help="write the JSON report here (docs/report.md)")
    p.add_argument("--report-detail", action="store_true",
                   help="the report also lists every object's and robot link's pose per keyframe "
                        "and path slice (several MB for a large tower; default: only where an "
                        "object moves)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--rerun", metavar="OUT.rrd", help="write a rerun recording")
    g.add_argument("--rerun-spawn", action="store_true", help="stream to a spawned rerun viewer")
    p.add_argument("--png", metavar="FILE", help="draw the final configuration")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def _reserve_s(args: argparse.Namespace) -> float:
    """Seconds kept, at the end of ``--time-limit``, for what follows planning: the
    report's serialization and write (tens of ms), a rerun recording's last data and
    rename, a PNG (matplotlib's import alone is most of a second) and the
    interpreter's exit. Measured on tower-25 and a 60-object tower (``hybrid bench
    budget``); the 10% + 1 s slack of the budget check covers the estimate's error."""
    s = 0.25 + 0.02 * args.time_limit
    if args.rerun:
        s += 0.3
    if args.png:
        s += 1.2
    return s


def run(args: argparse.Namespace) -> int:
    """Check the outputs, load, plan, write: see the module docstring for the exit codes.

    Why the phases are arranged so: every output is checked before anything else (a
    clash found after an hour of planning loses the hour); ``--time-limit`` counts
    from the process's start and bounds loading as well (a report says when the
    budget ran out while loading); SIGINT and SIGTERM stop the computing phases and
    wait while the report is written; a write that fails after the run is one message
    naming where the report could not go (exit 2), not a traceback."""
    from hybrid.api import StopSignals, TimeUp, hard_deadline, load, plan
    from hybrid.cli import process_start
    from hybrid.errors import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, InputError
    from hybrid.io import check_outputs, check_problem_size

    started = getattr(args, "started", None) or process_start()
    deadline = None
    if args.time_limit is not None:
        if not args.time_limit > 0:
            raise InputError(f"--time-limit must be > 0 seconds, got {args.time_limit}",
                             field="--time-limit")
        deadline = started + args.time_limit - _reserve_s(args)
    stem = Path(args.problem).stem
    files = check_outputs({"--json": args.json, "--rerun": args.rerun, "--png": args.png},
                          {"domain": args.domain, "problem": args.problem, "scene": args.scene},
                          defaults={"--json": f"{stem}.json", "--rerun": f"{stem}.rrd",
                                    "--png": f"{stem}.png"})
    check_problem_size(args.problem, args.max_objects)

    stops = StopSignals()
    problem = None
    logger = None
    solution = None
    cut: str | None = None  # why loading was cut ("interrupted", "time-limit")
    # outermost: a signal between computing and writing waits too; after an interrupted
    # run of the `hybrid` process itself, further signals are ignored until it exits
    with stops.deferred(ignore_after=getattr(args, "own_process", False)):
        for sig in getattr(args, "early_signals", None) or []:  # while the process started
            stops.record(sig)
        with stops.raising(), _discard_on_error(lambda: logger):
            try:
                if stops.first is not None:
                    raise KeyboardInterrupt
                with hard_deadline(deadline):
                    problem = load(args.domain, args.problem, scene=args.scene,
                                   objective=args.objective, objective_options=dict(args.objective_opt))
                    observers, logger, backend = _observers(args, problem, files.get("--rerun"))
            except KeyboardInterrupt:
                cut = "interrupted"
            except TimeUp:
                cut = "time-limit"
            progress = None
            try:
                if cut is None and problem is not None:
                    remaining = None if deadline is None else deadline - time.perf_counter()
                    if remaining is not None and remaining <= 0.05:
                        cut = "time-limit"
                    else:
                        if not args.quiet and sys.stderr.isatty():
                            from hybrid.cli.progress import SearchProgress

                            progress = SearchProgress(time_limit=remaining)
                            observers.append(progress)
                        solution = plan(problem, search=args.search, search_options=args.search_opt,
                                        seed=args.seed, time_limit=remaining, levels=args.levels,
                                        top_k=args.top_k, max_evaluations=args.max_evaluations,
                                        patience=args.patience,
                                        observers=observers, backend=backend)
                        if remaining is not None:
                            solution.inputs["time_limit"] = args.time_limit
                            solution.search["plan_time_limit"] = remaining
            except KeyboardInterrupt:  # outside search and levels (plan() keeps the best there)
                cut = cut or "interrupted"
            finally:
                if progress is not None:
                    progress.close()
        with stops.deferred():  # from here on a signal waits for the report
            if solution is None:
                solution = _empty_solution(args, cut or "interrupted",
                                           "loading" if problem is None else "search")
            if stops.first is not None:
                solution.stop_reason = "interrupted"
                solution.search["signal"] = stops.name
            interrupted = solution.stop_reason == "interrupted"
            if interrupted:
                print("hybrid plan: interrupted"
                      + (f" by {stops.name}" if stops.name else "")
                      + ("; reporting the best found so far" if problem is not None
                         else " while loading; reporting that"), file=sys.stderr)
            elif cut == "time-limit":
                print("hybrid plan: the time limit ran out before planning started", file=sys.stderr)
            solution.command = ["hybrid", *sys.argv[1:]] if sys.argv and "hybrid" in sys.argv[0] else []
            doc, failed = _write_outputs(solution, problem, logger, files, detail=args.report_detail)
            print(summary(doc))
            if failed:
                for opt, where, why in failed:
                    print(f"hybrid plan: error: the report was computed, but {opt} could not be "
                          f"written to {where}: {why}", file=sys.stderr)
                return EXIT_INPUT
        if stops.exit_code is not None:
            return stops.exit_code
        if interrupted:
            return EXIT_INTERRUPTED
        return EXIT_OK if doc["feasible"] else EXIT_FAILED


@contextmanager
def _discard_on_error(get_logger):  # type: ignore[no-untyped-def]
    """A run that fails (bad input found late) leaves no unfinished recording behind."""
    try:
        yield
    except BaseException:
        lg = get_logger()
        if lg is not None:
            lg.discard()
        raise


def _observers(args: argparse.Namespace, problem, rerun_path):  # type: ignore[no-untyped-def]
    """The rerun logger (if asked for) as an observer and a backend wrapper."""
    observers: list = []
    logger = backend = None
    if rerun_path is not None or args.rerun_spawn:
        from hybrid.viz.rerun_log import ObservedBackend, RerunLogger, run_ids

        app, rec = run_ids(args.problem, args.seed)
        logger = RerunLogger(rerun_path, spawn=args.rerun_spawn, application_id=app, recording_id=rec,
                             task=problem.task)
        if problem.scene is not None:
            logger.log_scene(problem.scene)
        observers.append(logger)
        backend = ObservedBackend(problem.backend(), logger)
    return observers, logger, backend


def _empty_solution(args: argparse.Namespace, reason: str, stage: str):  # type: ignore[no-untyped-def]
    """The report of a run cut before planning produced anything: what was asked,
    and where it stopped."""
    from hybrid.report import Solution

    sol = Solution(plan=[], skeleton=[], levels_run=(), seed=args.seed, stop_reason=reason)
    sol.search = {"strategy": args.search, "stop_reason": reason, "interrupted_in": stage}
    sol.inputs = {"domain": str(args.domain), "problem": str(args.problem),
                  "scene": None if args.scene is None else str(args.scene),
                  "objective": args.objective, "objective_options": dict(args.objective_opt),
                  "search": args.search, "search_options": list(args.search_opt),
                  "levels": args.levels, "time_limit": args.time_limit, "top_k": args.top_k,
                  "max_evaluations": args.max_evaluations}
    return sol


def _write_outputs(solution, problem, logger, files, detail=False):  # type: ignore[no-untyped-def]
    """Recording, report, picture -> (the report, failures). Each failure is
    collected (option, path, why), so one output that cannot be written does not
    stop the others."""
    from hybrid.io import atomic_write_json

    failed: list[tuple[str, Path, str]] = []
    doc = solution.to_json(detail=detail)
    if (problem is not None and not problem.geometric and doc["feasible"]
            and solution.stop_reason != "interrupted"):
        doc["validation"] = _validate_plain(problem.task, solution.skeleton)
        if doc["validation"]["valid"] is False:
            doc["feasible"] = False
    if logger is not None:
        try:
            logger.log_solution(solution, _path_violations(solution, problem) if problem is not None else [])
            logger.close()
        except OSError as exc:
            failed.append(("--rerun", files.get("--rerun"), exc.strerror or str(exc)))
    if "--json" in files:
        try:
            atomic_write_json(files["--json"], doc)
        except OSError as exc:
            failed.append(("--json", files["--json"], exc.strerror or str(exc)))
    if "--png" in files and problem is not None:
        from hybrid.viz.render import render_report

        try:
            render_report(doc, problem.scene, files["--png"])
        except OSError as exc:
            failed.append(("--png", files["--png"], exc.strerror or str(exc)))
    return doc, failed


def _path_violations(solution, problem) -> list[tuple[int, str]]:  # type: ignore[no-untyped-def]
    """The validator's first violations along the path (for the recording): where a
    path that is shown should not be trusted."""
    import re

    import numpy as np

    path = solution.path
    if problem.scene is None or path is None or not len(path.q) or not path.poses:
        return []
    from hybrid.validation_robot import check_robot_path

    reasons, _ = check_robot_path(problem.scene, np.asarray(path.q, float), path.poses, held=path.held)
    out = []
    for r in reasons:
        m = re.match(r"path step ([0-9.]+)", r)
        out.append((int(float(m.group(1))) if m else 0, r))
    return out


def _validate_plain(task, skeleton) -> dict:
    """A plain-PDDL plan checked by an implementation independent of our grounder:
    unified-planning's sequential plan validator, or for derived predicates (which
    unified-planning cannot represent) the lifted check on the ``pddl`` package's
    parse."""
    from hybrid.search.pddl import validate_plan, validator_name

    v = validate_plan(task, skeleton)
    return {"validator": validator_name(task), "valid": bool(v.valid), "reason": v.reason}


def _num(v: float) -> str:
    return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.6g}"


def _objective_lines(doc: dict) -> list[str]:
    """What the plan achieves, in the user's terms: for plain PDDL its length and
    cost (the search's score, -cost, meant nothing to a user); for a geometric
    objective its name, value, and terms, with the value's decomposition where the
    terms add up to it (the tower: reward r - f - action cost)."""
    plan = doc.get("plan") or []
    terms = doc.get("objective_terms") or {}
    inputs = doc.get("inputs") or {}
    if doc.get("objective") is None:
        return []
    if inputs.get("scene") is None:  # plain PDDL: the score is -cost
        cost = terms.get("plan_cost", -doc["objective"])
        return [f"plan length {len(plan)}, cost {_num(float(cost))}"]
    name = inputs.get("objective") or "objective"
    value = float(doc["objective"])
    line = f"objective {name}: {value:.4f}"
    r, f, ac = doc.get("reward"), terms.get("f"), terms.get("action_cost")
    shown = set()
    if r is not None and f is not None and abs(r - f - (ac or 0.0) - value) <= 1e-6 * max(1.0, abs(value)):
        line += f" = reward {r:.4f} - f {_num(f)}" + (f" - action cost {_num(ac)}" if ac else "")
        shown = {"f", "action_cost"}
    elif r is not None:
        line += f"  (reward {r:.4f})"
    lines = [line]
    rest = {k: v for k, v in terms.items() if k not in shown}
    if rest:
        lines.append("  terms: " + ", ".join(f"{k} {_num(float(v))}" for k, v in rest.items()))
    return lines


def _stop_words(doc: dict) -> str:
    """Why search stopped, in words a user can act on."""
    s = doc.get("search") or {}
    reason = s.get("stop_reason")
    inputs = doc.get("inputs") or {}
    opts = s.get("options") or {}
    if reason == "iterations":
        n = s.get("iterations")
        if opts.get("rollouts") == "auto":
            return (f"iterations: the default {n} rollouts without a time limit "
                    "(--time-limit S searches until it; --search-opt rollouts=N)")
        return f"iterations: {n} as asked"
    if reason == "stagnated":
        pat = inputs.get("patience")
        return ("stagnated: no better end state for "
                + (f"{pat:g} s" if isinstance(pat, (int, float)) else "a while")
                + " (--patience S; 0 searches for the whole share)")
    if reason == "time-limit":
        lim = s.get("plan_time_limit", inputs.get("time_limit"))
        return "time-limit" + (f" (planning had {lim:.3g} s; search gets 60% when levels 2/3 follow)"
                               if isinstance(lim, (int, float)) else "")
    if reason == "max-evaluations":
        return f"max-evaluations: {inputs.get('max_evaluations')} level-1 evaluations (--max-evaluations N)"
    if reason == "exhausted":
        return "exhausted: every action sequence was searched"
    if reason == "goal-found":
        return "goal-found"
    return str(reason)


def summary(doc: dict) -> str:
    lines = []
    plan = doc.get("plan") or []
    lines.append(f"plan ({len(plan)} actions):")
    lines += [f"  {i + 1:3d}. {a}" for i, a in enumerate(plan)]
    lines += _objective_lines(doc)
    geometric = (doc.get("inputs") or {}).get("scene") is not None
    for lv in ("end", "keyframes", "path"):
        r = doc["levels"].get(lv)
        if r is None or not geometric:  # plain PDDL's "end state" is the plan's cost, said above
            continue
        flag = "feasible" if r["feasible"] else "INFEASIBLE"
        lines.append(f"{lv:>10}: {flag:10}  cost {r['cost']:.4g}  max|eq| {r['max_eq']:.2e}  "
                     f"max ineq {r['max_ineq']:.2e}  {r['time_s']:.3f} s"
                     + (f"  ({r['status']})" if r.get("status") and not r["feasible"] else ""))
    path = doc.get("path") or {}
    if path.get("t"):
        lines.append(f"{'motion':>10}: {len(path['q'])} slices, {path['t'][-1]:.1f} s at the joints' "
                     "velocity and acceleration limits")
    s = doc.get("search", {})
    lines.append(f"search: {s.get('strategy')}  evaluated {s.get('evaluated')}  "
                 f"expanded {s.get('expanded')}  total {doc['time_s']:.2f} s")
    lines.append(f"  stopped: {_stop_words(doc)}")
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
