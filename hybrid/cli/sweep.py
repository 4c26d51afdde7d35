"""`hybrid sweep`: instances x strategies x seeds on a process pool or Ray.

Exit codes: 0 every row ok; 1 some rows failed (they are in the file, with the
error); 2 bad input, or another sweep holds --out (an exclusive lock for the whole
sweep); 130 / 143 interrupted by SIGINT / SIGTERM (the workers are killed,
finished rows are kept: rerun with --resume). Workers also die when the driver is
killed outright (see :mod:`hybrid.scale.executor`).
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

EXAMPLES = """examples:
  hybrid sweep --instances tower:10-29 --count 50 --strategies mcts --search-opt rollouts=100 \\
      --seeds 0-4 --workers 2 --out out/sweep.jsonl
  hybrid sweep --instances 'pddl/tower/tower-*-s0.pddl' --strategies mcts,beam \\
      --search-opt mcts:rollouts=50 --search-opt beam:width=4 --seeds 0,1 --out out/files.jsonl
  hybrid sweep ... --out out/sweep.jsonl --resume          # continue an interrupted sweep
  hybrid sweep ... --executor ray --address auto           # on a running Ray cluster

instances: NAME:N | NAME:A-B[:key=value...] with NAME an instance generator (tower,
blocksworld, cup, or a plugin of the hybrid.instances group; --count instances,
generator seeds from --instance-seed; e.g. tower:10-29:blocks=0.3) | a glob of PDDL problem files (scene: STEM.yaml beside it, in
--scene-dir, or in ../../geometry/; domain: --domain or domain.pddl beside it).
"""


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if not part:
                continue
            if "-" in part[1:]:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 0,1,2 or 0-9, got '{text}'") from None
    return out


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run instances x strategies x seeds in parallel (pool or Ray)",
                       description="Plan many instances with several strategies and seeds; rows "
                                   "are streamed to a JSON-lines file as they finish, then a "
                                   "summary table (median and IQR per strategy and size).",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instances", action="append", required=True, metavar="SPEC",
                   help="GENERATOR:N, GENERATOR:A-B (tower, blocksworld, cup, ...) or a "
                   "problem-file glob; repeatable")
    p.add_argument("--count", type=int, default=10, metavar="N",
                   help="instances per generator spec (default 10)")
    p.add_argument("--instance-seed", type=int, default=0, metavar="S",
                   help="first generator seed of generator specs (default 0)")
    p.add_argument("--domain", metavar="FILE", help="PDDL domain (default: the generator's bundled "
                   "domain, domain.pddl beside each problem file)")
    p.add_argument("--scene-dir", metavar="DIR", help="where problem files' scenes are")
    p.add_argument("--objective", metavar="NAME", help="objective plugin (default: the domain's "
                   "';; hybrid: objective' declaration, else tower)")
    p.add_argument("--strategies", default="mcts", metavar="A,B",
                   help="comma-separated strategy names (default mcts)")
    p.add_argument("--search-opt", action="append", default=[], metavar="[STRATEGY:]K=V",
                   help="strategy option; with a STRATEGY: prefix only for that one; repeatable")
    p.add_argument("--seeds", type=_seeds, default=[0], metavar="LIST",
                   help="search seeds: 0,1,2 or 0-9 (default 0)")
    p.add_argument("--levels", choices=("end", "keyframes", "path"), default="end",
                   help="last level to run (default end)")
    p.add_argument("--time-limit", type=float, metavar="S", help="per-run time limit in seconds")
    p.add_argument("--top-k", type=int, default=5, metavar="K",
                   help="candidates refined by levels 2/3 (default 5)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="parallel workers (default: the number of CPUs)")
    p.add_argument("--executor", choices=("local", "ray", "inline"), default="local",
                   help="local process pool (default), Ray (pip install 'hybrid[ray]') or "
                        "inline (this process, one at a time: for debugging)")
    p.add_argument("--address", metavar="ADDR",
                   help="Ray cluster address, e.g. auto or ray://HOST:10001 (default: start Ray "
                        "locally with --workers CPUs; on a cluster --workers sets how many runs "
                        "are in flight, x2)")
    p.add_argument("--unit-timeout", type=float, metavar="S",
                   help="seconds per run before its worker is killed (a failed row); default none")
    p.add_argument("--out", required=True, metavar="ROWS.jsonl", help="result rows, one JSON per line")
    p.add_argument("--resume", action="store_true", help="skip units already in --out")
    p.add_argument("--retry-failed", action="store_true", help="with --resume: rerun failed rows")
    p.add_argument("--overwrite", action="store_true", help="start --out afresh")
    p.add_argument("--bucket", type=int, default=5, metavar="W", help="size bucket width (default 5)")
    p.add_argument("--summary-json", metavar="FILE", help="also write the summary table as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def _split_options(strategies: list[str], opts: list[str]) -> tuple[tuple[str, ...], dict[str, tuple[str, ...]]]:
    from hybrid.errors import InputError

    common: list[str] = []
    per: dict[str, list[str]] = {}
    for o in opts:
        head, sep, rest = o.partition(":")
        if sep and "=" not in head:
            if head not in strategies:
                raise InputError(f"--search-opt {o}: '{head}' is not among --strategies "
                                 f"({', '.join(strategies)})", field="--search-opt")
            o = rest
            per.setdefault(head, []).append(o)
        else:
            common.append(o)
        if "=" not in o:
            raise InputError(f"--search-opt expects [STRATEGY:]K=V, got '{o}'", field="--search-opt")
    return tuple(common), {k: tuple(v) for k, v in per.items()}


def run(args: argparse.Namespace) -> int:
    from hybrid.api import StopSignals
    from hybrid.bench import format_table
    from hybrid.errors import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, InputError
    from hybrid.io import atomic_write_json, check_outputs
    from hybrid.scale.executor import make_executor
    from hybrid.scale.instances import parse_instances
    from hybrid.scale.summary import COLUMNS, summarize
    from hybrid.scale.sweep import SweepConfig, build_units, run_sweep

    if args.retry_failed and not args.resume:
        raise InputError("--retry-failed needs --resume", field="--retry-failed")
    if args.time_limit is not None and not args.time_limit > 0:
        raise InputError(f"--time-limit must be > 0, got {args.time_limit}", field="--time-limit")
    if args.summary_json:
        check_outputs({"--summary-json": args.summary_json}, {"--out": args.out})
    strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
    if not strategies:
        raise InputError("--strategies is empty", field="--strategies")
    common, per = _split_options(strategies, args.search_opt)
    instances = parse_instances(args.instances, args.count, args.instance_seed, args.domain,
                                args.scene_dir)
    cfg = SweepConfig(instances=instances, strategies=strategies, seeds=list(args.seeds),
                      options=per, common_options=common, levels=args.levels,
                      time_limit=args.time_limit, top_k=args.top_k, objective=args.objective)
    _check_options(cfg)
    units = build_units(cfg)
    progress = None
    if not args.quiet and sys.stderr.isatty():
        progress = _Progress()
    executor = make_executor(args.executor, args.workers, args.address, args.unit_timeout)
    interrupted = False
    result = None
    stops = StopSignals()  # SIGTERM (timeout, schedulers) ends the sweep like Ctrl-C
    try:
        with stops.raising(), executor:
            result = run_sweep(units, executor, args.out, resume=args.resume,
                               overwrite=args.overwrite, retry_failed=args.retry_failed,
                               on_row=progress.row if progress else None,
                               on_start=progress.start if progress else None)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if progress is not None:
            progress.close()
    if interrupted or result is None:
        print(f"hybrid sweep: interrupted; finished rows are in {args.out} (rerun with --resume)",
              file=sys.stderr)
        return stops.exit_code or EXIT_INTERRUPTED
    table = summarize(result.rows, args.bucket)
    print(format_table(table, COLUMNS))
    print(f"{result.computed} run, {result.skipped} skipped (already in {args.out}), "
          f"{result.failed} failed; {result.wall_s:.1f} s on {result.executor} x{result.workers}"
          + (f" ({result.per_minute:.1f} runs/min)" if result.computed else "")
          + (f"; Ray start-up {result.startup_s:.1f} s" if result.startup_s else ""))
    for r in result.rows:
        if r.get("status") != "ok":
            print(f"  failed: {r.get('key')}: {r.get('error')}", file=sys.stderr)
    if args.summary_json:
        atomic_write_json(args.summary_json, table)
    return EXIT_FAILED if any(r.get("status") != "ok" for r in result.rows) else EXIT_OK


def _check_options(cfg) -> None:  # type: ignore[no-untyped-def]
    """Bad options fail before any worker starts (parse them once per strategy)."""
    from hybrid.search import make_strategy

    for s in cfg.strategies:
        make_strategy(s, list(cfg.common_options) + list(cfg.options.get(s, ())))


class _Progress:
    """rich progress bar on stderr: rows done, failures, rate, ETA."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.failed = 0
        self.p = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("{task.fields[failed]} failed"), TimeElapsedColumn(),
                          TimeRemainingColumn(), TextColumn("{task.fields[last]}"),
                          console=Console(stderr=True), transient=False)
        self.task: Any = None

    def start(self, total: int, skipped: int) -> None:
        self.p.start()
        self.task = self.p.add_task("sweep", total=total, completed=skipped, failed=0, last="")

    def row(self, row: dict) -> None:
        if row.get("status") != "ok":
            self.failed += 1
        obj = row.get("objective")
        last = f"{row.get('instance')} {row.get('strategy')} s{row.get('seed')}" + (
            f" -> {obj:.3g}" if isinstance(obj, float) else "")
        self.p.update(self.task, advance=1, failed=self.failed, last=last)

    def close(self) -> None:
        self.p.stop()
