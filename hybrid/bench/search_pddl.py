"""Plain PDDL through our search layer, beside Fast Downward.

For every domain/problem pair under ``--corpus`` (default ``../shared/corpus/pddl``):
what the problem uses (``features``), whether we read it (``parsed``; the error
otherwise), and for each strategy whether it solved it, the plan's length and
cost, whether unified-planning's ``sequential_plan_validator`` accepts it
(``valid``; with derived predicates, which unified-planning cannot represent,
:mod:`hybrid.symbolic.lifted_check`) and our search time (``time_s``; loading and grounding is
``load_s``). The reference, Fast Downward (``--reference fast-downward``, the
default when ``up-fast-downward`` is installed), runs its own driver on the same
files with ``--alias lama-first`` (a satisficing configuration; it reads ADL
and derived predicates itself); its time is the process's wall time, start-up
included. A summary row per strategy closes the table: problems solved, and on
the problems both solve the median of our cost / Fast Downward's and of our
time / Fast Downward's. The compiled kernels are made ready before the first
timed search (see :func:`_warm_up`).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path
from typing import TYPE_CHECKING

from hybrid.search.fast_downward import fast_downward

if TYPE_CHECKING:
    from hybrid.symbolic.task import Task

DESCRIPTION = "plain-PDDL corpus: our strategies vs Fast Downward (length, cost, time)"

COLUMNS = ["domain", "problem", "features", "parsed", "strategy", "solved", "plan_length",
           "plan_cost", "valid", "time_s", "fd_plan_length", "fd_plan_cost", "fd_time_s",
           "expanded", "stop", "load_s"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--corpus", metavar="DIR", default=None,
                        help="PDDL corpus folder (default: ../shared/corpus/pddl beside the repo)")
    parser.add_argument("--strategies", default="best-first,beam",
                        help="comma-separated strategy names (default: best-first,beam)")
    parser.add_argument("--search-opt", action="append", default=[], metavar="NAME:KEY=VALUE",
                        help="option for one strategy, e.g. beam:width=32 (repeatable)")
    parser.add_argument("--time-limit", type=float, default=60.0,
                        help="seconds per problem and strategy (default 60)")
    parser.add_argument("--filter", default="", help="only problems whose name contains this")
    parser.add_argument("--reference", choices=("fast-downward", "none"), default="fast-downward",
                        help="planner run beside ours (default fast-downward, when installed)")
    parser.add_argument("--no-fd", action="store_true", help="same as --reference none")
    parser.add_argument("--seed", type=int, default=0)


def _strategy_options(items: list[str], names: list[str]) -> dict[str, list[str]]:
    from hybrid.errors import InputError

    out: dict[str, list[str]] = {n: [] for n in names}
    for item in items:
        name, sep, kv = item.partition(":")
        if not sep or name not in out:
            raise InputError(f"expected STRATEGY:KEY=VALUE with STRATEGY in {', '.join(names)}, "
                             f"got {item!r}", field="--search-opt")
        out[name].append(kv)
    return out


def _plan_cost(task: Task, names: list[str]) -> float | None:
    try:
        return float(sum(task.action_cost(task.action_index(n)) for n in names))
    except KeyError:
        return None


def summary_rows(rows: list[dict]) -> list[dict]:
    """One row per strategy: solved counts, median cost and time ratios vs the reference."""
    out = []
    for strat in dict.fromkeys(r["strategy"] for r in rows if r.get("strategy")):
        rs = [r for r in rows if r.get("strategy") == strat]
        both = [r for r in rs if r["solved"] and r.get("fd_plan_cost") is not None]
        cost_r = [r["plan_cost"] / r["fd_plan_cost"] for r in both if r["fd_plan_cost"] > 0]
        time_r = [r["time_s"] / r["fd_time_s"] for r in both if r.get("fd_time_s")]
        out.append({
            "domain": "summary", "problem": f"{len(rs)} problems", "strategy": strat,
            "parsed": sum(bool(r["parsed"]) for r in rs),
            "solved": sum(bool(r["solved"]) for r in rs),
            "fd_plan_length": sum(r.get("fd_plan_length") is not None for r in rs),
            "plan_cost": statistics.median(cost_r) if cost_r else None,
            "time_s": statistics.median(time_r) if time_r else None,
            "valid": sum(r["valid"] is True for r in rs),
            "features": "solved: ours / fd in fd_plan_length; plan_cost, time_s: median "
                        "ours/fd where both solve",
        })
    return out


def _warm_up() -> None:
    """Compile the numba kernels (or load them from the disk cache) before the first
    timed search, as Fast Downward's binary is compiled before it runs; the time
    goes to stderr (seconds right after installing, milliseconds later)."""
    import sys
    import time

    from hybrid.symbolic import mutex, relaxation

    t = time.perf_counter()
    relaxation.warm_up()
    mutex.warm_up()
    print(f"search-pddl: compiled kernels ready in {time.perf_counter() - t:.2f} s "
          "(not counted in time_s)", file=sys.stderr)


def run(args: argparse.Namespace) -> list[dict]:
    from hybrid.errors import InputError
    from hybrid.lgp import SymbolicBackend
    from hybrid.search import Limits, SearchProblem, make_strategy
    from hybrid.search.corpus import default_corpus, find_problems, load_corpus_task
    from hybrid.search.pddl import validate_plan

    root = Path(args.corpus) if args.corpus else default_corpus()
    if not root.is_dir():
        raise InputError("PDDL corpus folder not found", file=root, field="--corpus")
    names = [s.strip() for s in args.strategies.split(",") if s.strip()]
    opts = _strategy_options(args.search_opt, names)
    strategies = {n: make_strategy(n, opts[n]) for n in names}  # bad names fail before any work
    use_fd = args.reference == "fast-downward" and not args.no_fd
    _warm_up()
    rows: list[dict] = []
    for cp in find_problems(root, families=("",)):
        if args.filter and args.filter not in cp.name:
            continue
        domain, problem = cp.name.rsplit("/", 1) if "/" in cp.name else ("", cp.name)
        base = {"domain": domain, "problem": problem}
        fd_plan, fd_cost, fd_t = fast_downward(cp.domain, cp.problem, args.time_limit) \
            if use_fd else (None, None, None)
        try:
            task, _ = load_corpus_task(cp)
        except InputError as exc:
            for n in strategies:
                rows.append(base | {"features": str(exc)[-80:], "parsed": False, "strategy": n,
                                    "solved": False, "valid": None,
                                    "fd_plan_length": None if fd_plan is None else len(fd_plan),
                                    "fd_plan_cost": fd_cost, "fd_time_s": fd_t})
            continue
        load_s = task.parse_time_s + task.ground_time_s
        if fd_plan is not None and task.grounding.has_costs:
            fd_cost = _plan_cost(task, fd_plan) if _plan_cost(task, fd_plan) is not None else fd_cost
        for n, strat in strategies.items():
            sp = SearchProblem(task, SymbolicBackend(task),
                               Limits(time_limit=args.time_limit, seed=args.seed))
            res = strat.search(sp)
            valid = None
            if res.found:
                valid = validate_plan(task, res.best_skeleton).valid
            skel = list(res.best_skeleton) if res.found else []
            rows.append(base | {
                "features": ", ".join(task.features) or "strips", "parsed": True,
                "strategy": n, "solved": bool(res.found),
                "plan_length": len(skel) if res.found else None,
                "plan_cost": float(sum(task.action_cost(a) for a in skel)) if res.found else None,
                "valid": valid, "time_s": res.time_s,
                "fd_plan_length": None if fd_plan is None else len(fd_plan),
                "fd_plan_cost": fd_cost, "fd_time_s": fd_t,
                "expanded": res.expanded, "stop": res.stop_reason, "load_s": load_s,
            })
    return rows + summary_rows(rows)
