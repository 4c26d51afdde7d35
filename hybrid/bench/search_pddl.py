"""Plain PDDL through our search layer, beside Fast Downward.

For every blocksworld and hanoi problem of ``../shared/corpus/pddl``: each
strategy's plan length and time (on the symbolic-only backend: goals terminal),
whether unified-planning's ``sequential_plan_validator`` accepts the plan, and
Fast Downward's plan length and time (``up-fast-downward``'s default
``fast-downward`` engine, a satisficing LAMA-style configuration, through
unified-planning; its time includes starting its process). ``time_s`` is our
search alone; loading and grounding the task is ``load_s``.
"""

from __future__ import annotations

import argparse
from typing import Any

DESCRIPTION = "plain-PDDL corpus (blocksworld, hanoi): our strategies vs Fast Downward"

COLUMNS = ["problem", "strategy", "plan_length", "time_s", "valid", "fd_plan_length", "fd_time_s",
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
    parser.add_argument("--no-fd", action="store_true", help="skip Fast Downward")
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


def _fast_downward(task: Any, time_limit: float) -> tuple[int | None, float | None]:
    import time

    from unified_planning.engines import PlanGenerationResultStatus as S
    from unified_planning.shortcuts import OneshotPlanner

    task.up_problem.environment.credits_stream = None
    t0 = time.perf_counter()
    try:
        with OneshotPlanner(name="fast-downward") as planner:
            res = planner.solve(task.up_problem, timeout=time_limit)
    except Exception:  # FD missing or crashed: the row says '-' instead of aborting the table
        return None, None
    dt = time.perf_counter() - t0
    if res.status in (S.SOLVED_SATISFICING, S.SOLVED_OPTIMALLY) and res.plan is not None:
        return len(res.plan.actions), dt
    return None, dt


def run(args: argparse.Namespace) -> list[dict]:
    from pathlib import Path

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
    rows: list[dict] = []
    for cp in find_problems(root):
        if args.filter and args.filter not in cp.name:
            continue
        task, _ = load_corpus_task(cp)
        load_s = task.parse_time_s + task.ground_time_s
        fd_len, fd_t = (None, None) if args.no_fd else _fast_downward(task, args.time_limit)
        for n, strat in strategies.items():
            problem = SearchProblem(task, SymbolicBackend(task),
                                    Limits(time_limit=args.time_limit, seed=args.seed))
            res = strat.search(problem)
            valid = validate_plan(task, res.best_skeleton).valid if res.found else False
            rows.append({
                "problem": cp.name, "strategy": n,
                "plan_length": len(res.best_skeleton) if res.found else None,
                "time_s": res.time_s, "valid": valid,
                "fd_plan_length": fd_len, "fd_time_s": fd_t,
                "expanded": res.expanded, "stop": res.stop_reason, "load_s": load_s,
            })
    return rows
