"""`hybrid generate tower --objects N --seed S --out DIR`: random problem + scene files."""

from __future__ import annotations

import argparse
import math


def _nonneg_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {s!r}") from None
    if math.isnan(v):
        raise argparse.ArgumentTypeError("not a number: nan")
    return v


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="generate random problem instances (PDDL + scene)")
    gsub = p.add_subparsers(dest="generator", metavar="KIND", required=True)
    t = gsub.add_parser(
        "tower",
        help="random tower instance after the paper's distribution",
        description="Writes DIR/tower-<N>-s<S>.pddl (for pddl/tower/domain.pddl) and its scene "
        "tower-<N>-s<S>.yaml. Same arguments -> byte-identical files.",
    )
    t.add_argument("--objects", type=int, default=None, metavar="N",
                   help="number of pieces (default: 10 + rnd(20), as in the paper)")
    t.add_argument("--seed", type=int, default=0, metavar="S")
    t.add_argument("--out", required=True, metavar="DIR", help="directory for the .pddl (and the .yaml)")
    t.add_argument("--scene-out", metavar="DIR", default=None,
                   help="directory for the scene .yaml (default: --out)")
    t.add_argument("--blocks", type=_nonneg_float, default=0.0, metavar="FRACTION",
                   help="probability that a piece is a block (cube); default 0 = the paper's mix")
    t.set_defaults(func=_run_tower)


def _out_dir(path: str, option: str):
    from pathlib import Path

    from hybrid.errors import InputError

    d = Path(path)
    if d.exists() and not d.is_dir():
        raise InputError(f"{option} must be a directory", file=d, field=option)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {option} directory: {exc.strerror}", file=d, field=option) from None
    return d


def _run_tower(args: argparse.Namespace) -> int:
    from hybrid.io import atomic_write_text, check_writable
    from hybrid.world.tower import generate_tower

    inst = generate_tower(args.objects, args.seed, args.blocks)  # validates before touching files
    out = _out_dir(args.out, "--out")
    scene_dir = _out_dir(args.scene_out, "--scene-out") if args.scene_out else out
    pddl_path = check_writable(out / f"{inst.name}.pddl", "PDDL output")
    scene_path = check_writable(scene_dir / f"{inst.name}.yaml", "scene output")
    atomic_write_text(pddl_path, inst.pddl)
    atomic_write_text(scene_path, inst.scene)
    counts = {k: sum(p.kind == k for p in inst.pieces) for k in ("cylinder", "board", "block")}
    print(f"{pddl_path}\n{scene_path}\n"
          f"{len(inst.pieces)} pieces: {counts['cylinder']} cylinders, {counts['board']} boards, {counts['block']} blocks")
    return 0
