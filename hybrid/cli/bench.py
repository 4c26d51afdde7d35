"""`hybrid bench NAME [--json FILE] [options]`: run one benchmark, print its table."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    from hybrid import bench

    p = sub.add_parser("bench", help="run a benchmark and print its table")
    bsub = p.add_subparsers(dest="benchmark", metavar="NAME", required=True)
    for name in bench.available():
        mod = bench.load(name)
        bp = bsub.add_parser(name.replace("_", "-"), help=getattr(mod, "DESCRIPTION", ""))
        bp.add_argument("--json", metavar="FILE", help="also write the rows as a JSON list")
        mod.add_arguments(bp)
        bp.set_defaults(func=_run, bench_module=mod)


def _run(args: argparse.Namespace) -> int:
    from hybrid.bench import format_table
    from hybrid.io import atomic_write_json, check_writable

    if args.json:
        check_writable(args.json, "--json")
    mod = args.bench_module
    rows = mod.run(args)
    fmt = getattr(mod, "format_rows", None)  # a benchmark of sentences, not numbers, may lay them out
    print(fmt(rows, args) if fmt else format_table(rows, getattr(mod, "COLUMNS", None)))
    sys.stdout.flush()
    if args.json:
        atomic_write_json(args.json, rows)
    return 0
