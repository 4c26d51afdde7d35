"""`hybrid generate KIND ...`: random problem + scene files.

Kinds: ``tower`` (pddl/tower), ``blocksworld`` and ``cup`` (the single-table domains,
:mod:`hybrid.world.generators`), and ``scene`` (a scene for a hand-written
blocksworld or cup problem). Same arguments -> byte-identical files.
"""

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
    _add_single_table(gsub)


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


def _add_single_table(gsub: argparse._SubParsersAction) -> None:
    b = gsub.add_parser(
        "blocksworld",
        help="random blocksworld instance: initial stacks and a goal configuration",
        description="Writes DIR/blocks-gen-<N>-s<S>.pddl (for pddl/blocksworld/domain.pddl: random "
        "initial stacks, a different random goal configuration) and its scene "
        "blocks-gen-<N>-s<S>.yaml (0.1 m cubes on one table). Same arguments -> byte-identical files.",
    )
    b.add_argument("--blocks", type=int, required=True, metavar="N", help="number of blocks")
    b.add_argument("--seed", type=int, default=0, metavar="S")
    b.add_argument("--out", required=True, metavar="DIR", help="directory for the .pddl (and the .yaml)")
    b.add_argument("--scene-out", metavar="DIR", default=None,
                   help="directory for the scene .yaml (default: --out)")
    b.set_defaults(func=_run_blocksworld)

    c = gsub.add_parser(
        "cup",
        help="random cup instance: boards, blocks, cylinders and one cup on a table",
        description="Writes DIR/cup-gen-<N>-s<S>.pddl (for pddl/cup/domain.pddl; objective "
        "cup-height) and its scene cup-gen-<N>-s<S>.yaml: N support pieces drawn as in the "
        "tower generator (plus blocks) and the cup. Same arguments -> byte-identical files.",
    )
    c.add_argument("--objects", type=int, required=True, metavar="N",
                   help="number of support pieces (boards, blocks, cylinders), besides the cup")
    c.add_argument("--seed", type=int, default=0, metavar="S")
    c.add_argument("--out", required=True, metavar="DIR", help="directory for the .pddl (and the .yaml)")
    c.add_argument("--scene-out", metavar="DIR", default=None,
                   help="directory for the scene .yaml (default: --out)")
    c.add_argument("--blocks", type=_nonneg_float, default=0.25, metavar="FRACTION",
                   help="probability that a piece is a block (cube); default 0.25")
    c.set_defaults(func=_run_cup)

    s = gsub.add_parser(
        "scene",
        help="a scene for a hand-written blocksworld or cup problem",
        description="Reads the problem's initial state (types give shapes, on facts give stacks) "
        "and writes a scene file for it: one table, pieces laid out at random (seeded).",
    )
    s.add_argument("domain", help="PDDL domain file (blocksworld or cup)")
    s.add_argument("problem", help="PDDL problem file")
    s.add_argument("--seed", type=int, default=0, metavar="S")
    s.add_argument("--out", required=True, metavar="FILE", help="the scene .yaml to write")
    s.set_defaults(func=_run_scene)


def _write_instance(args: argparse.Namespace, inst) -> tuple:
    from hybrid.io import atomic_write_text, check_writable

    out = _out_dir(args.out, "--out")
    scene_dir = _out_dir(args.scene_out, "--scene-out") if args.scene_out else out
    pddl_path = check_writable(out / f"{inst.name}.pddl", "PDDL output")
    scene_path = check_writable(scene_dir / f"{inst.name}.yaml", "scene output")
    atomic_write_text(pddl_path, inst.pddl)
    atomic_write_text(scene_path, inst.scene)
    return pddl_path, scene_path


def _run_blocksworld(args: argparse.Namespace) -> int:
    from hybrid.world.generators import generate_blocksworld

    inst = generate_blocksworld(args.blocks, args.seed)  # validates before touching files
    pddl_path, scene_path = _write_instance(args, inst)
    print(f"{pddl_path}\n{scene_path}\n"
          f"{sum(len(s) for s in inst.stacks)} blocks: {len(inst.stacks)} initial stacks, "
          f"{len(inst.goal)} goal stacks")
    return 0


def _run_cup(args: argparse.Namespace) -> int:
    from hybrid.world.generators import generate_cup

    inst = generate_cup(args.objects, args.seed, args.blocks)
    pddl_path, scene_path = _write_instance(args, inst)
    kinds = [s[0].kind for s in inst.stacks]
    print(f"{pddl_path}\n{scene_path}\n"
          f"{len(kinds) - 1} pieces: {kinds.count('cylinder')} cylinders, {kinds.count('board')} boards, "
          f"{kinds.count('block')} blocks; and the cup")
    return 0


def _run_scene(args: argparse.Namespace) -> int:
    import tempfile
    from pathlib import Path

    from hybrid.errors import InputError
    from hybrid.io import atomic_write_text, check_writable
    from hybrid.symbolic import load_task
    from hybrid.world import load_scene
    from hybrid.world.generators import scene_for_task

    if args.seed < 0:
        raise InputError(f"--seed must be non-negative, got {args.seed}", field="--seed")
    task = load_task(args.domain, args.problem)
    text = scene_for_task(task, args.seed,
                          header=f"scene of {Path(args.problem).name} (hand-written problem)\n"
                          f"made by: hybrid generate scene {args.domain} {args.problem} --seed {args.seed}")
    out = Path(args.out)
    if out.is_dir():
        raise InputError("--out is a directory; give the scene file to write", file=out, field="--out")
    if out.parent != Path(""):
        _out_dir(str(out.parent), "--out")
    path = check_writable(out, "scene output")
    with tempfile.TemporaryDirectory() as tmp:  # check before replacing anything
        probe = Path(tmp) / path.name
        probe.write_text(text, encoding="utf-8")
        load_scene(probe, task=task)  # the builder's own check: it loads and matches :init
    atomic_write_text(path, text)
    print(path)
    return 0
