"""`hybrid bench lgp-end`: level-1 time per end state vs number of objects.

End states come from random symbolic rollouts on generated tower instances
(``hybrid.world.tower.generate_tower``, the paper's distribution): a uniformly
random walk that never picks a piece it could not place again and never puts a
board on two posts of unequal height, run until no action applies, so every
piece that can be placed is (the paper's full rollouts; ``--any-rollouts``
drops the height rule, and then almost every large end state is rejected
structurally before any optimization). Each end state is solved from three starts: ``qp`` (the convex warm
start from the naive layout), ``naive`` (the deterministic layout alone) and
``random`` (the 2015 code's +-0.1 m / random-yaw start). Times and iterations
are medians over the end states that reached the optimizer (``optimized``);
end states rejected structurally (posts of unequal height under one board)
cost ~0.1 ms and count as infeasible in ``feasible_frac``. ``best_frac`` is the
share of end states where that start's feasible optimum was the best of the
three (within 1e-4 in f): the answer to "does the warm start find better optima".
``--repeats R`` times each solve by the fastest of R (the results are the same
each time). Rows ``10-30`` and ``40-60`` pool the end states of the sizes in those bins (the
bins in which issue #5 quotes the author's 2015 medians and sets its targets).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

DESCRIPTION = "level-1 (end-state) time, iterations and scores vs objects, with/without the warm start"
COLUMNS = ["objects", "end_states", "optimized", "median_placed", "method", "warm_start", "median_time_s",
           "p90_time_s", "feasible_frac", "median_iterations", "median_evaluations",
           "median_score", "best_frac"]
STARTS = (("qp", True, "naive"), ("naive", False, "naive"), ("random", False, "random"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--objects", type=int, nargs="+", default=[10, 20, 30, 40, 60, 100],
                        metavar="N", help="instance sizes (default: 10 20 30 40 60 100)")
    parser.add_argument("--end-states", type=int, default=None, metavar="K",
                        help="end states per size (default: 24 up to 30 objects, 12 up to 60, 6 above)")
    parser.add_argument("--instances", type=int, default=3, help="generated instances per size")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--any-rollouts", dest="level_rollouts", action="store_false",
                        help="let rollouts put boards on posts of unequal height (then nearly every "
                             "end state above ~20 objects is rejected structurally)")
    parser.add_argument("--precision", choices=["fast", "precise"], default="fast",
                        help="level-1 solver preset (hybrid.lgp.level1.solve.level1_solver_options)")
    parser.add_argument("--method", choices=["sqp", "al"], nargs="+", default=None,
                        help="level-1 solver(s) to compare: trust-region SQP and/or the augmented Lagrangian "
                             "(default: the one hybrid.komo.solve picks for psi, the SQP)")
    parser.add_argument("--starts", nargs="+", default=[s[0] for s in STARTS],
                        choices=[s[0] for s in STARTS], help="which starts to compare")
    parser.add_argument("--repeats", type=int, default=1, metavar="R",
                        help="solve each end state R times and time it by the fastest (the same "
                             "result each time: on a shared machine the minimum filters out the "
                             "interruptions, as timeit does; default 1)")


def _tops(task, state, geo) -> dict[str, float]:
    """Top height of every object in ``state``'s support forest (contact chain)."""
    ks = task.kinematics(state)
    memo: dict[str, float] = {}

    def top(x: str) -> float:
        if x not in memo:
            sup = ks.supporters(x)
            b = geo[x]
            base = max(top(y) for y in sup) if sup else b.position[2] - 0.5 * b.height
            memo[x] = base + b.height
        return memo[x]

    return {x: top(x) for x in ks.order if x in geo}


def capacity(board, post) -> int:
    """How many posts like ``post`` fit on (or under) ``board`` on a square grid
    with their centres in the board's area shrunk by the post's half extent."""
    import math

    r = max(post.hx, post.hy)
    nx = math.floor(max(board.hx - r, 0.0) / r + 1e-9) + 1
    ny = math.floor(max(board.hy - r, 0.0) / r + 1e-9) + 1
    return nx * ny


def full_rollout(task, rng, max_steps: int, geo=None) -> list[int]:
    """Random walk that skips picks leading to a dead end (no place applies);
    with ``geo``, also placements level 1 would reject at once: a board on two
    posts whose tops differ, or on two posts that cannot both fit under it, and
    one post more on a board than fit on it (grid packing). Every placeable
    piece ends up placed."""
    s, plan = task.init, []
    for _ in range(max_steps):
        app = list(task.applicable(s))
        rng.shuffle(app)
        tops = None
        kids = None
        for a in app:
            name = task.action_name(a)
            if geo is not None and name.startswith("(place-board-on-two-posts"):
                _, b, p, q = name.strip("()").split()
                tops = tops if tops is not None else _tops(task, s, geo)
                if abs(tops[p] - tops[q]) > 1e-4 or capacity(geo[b], geo[p]) < 2:
                    continue
            if geo is not None and name.startswith("(place-post-on-board"):
                _, x, b = name.strip("()").split()
                kids = kids if kids is not None else task.kinematics(s).children
                if len(kids.get(b, ())) + 1 > capacity(geo[b], geo[x]):
                    continue
            s2 = task.successor(s, a)
            if not name.startswith("(pick") or len(task.applicable(s2)):
                break
        else:
            break
        plan.append(int(a))
        s = s2
    return plan


def instance(n: int, seed: int, tmp: Path, domain: Path):
    """(task, geometry) of a generated tower instance with n pieces.

    Above ~60 pieces the side table cannot hold them without overlap, so the
    generator refuses; level 1 never looks at where unplaced pieces lie, so the
    geometry is then built from the same drawn pieces (sizes after the paper's
    distribution) standing at one point of the side table."""
    import numpy as np

    from hybrid.errors import InputError
    from hybrid.lgp.level1.geometry import Body, geometry_from_scene
    from hybrid.symbolic import load_task
    from hybrid.world import load_scene
    from hybrid.world import tower as tw

    try:
        ti = tw.generate_tower(n, seed)
        prob, scn = tmp / f"{ti.name}.pddl", tmp / f"{ti.name}.yaml"
        prob.write_text(ti.pddl)
        scn.write_text(ti.scene)
        return load_task(domain, prob), geometry_from_scene(load_scene(scn))
    except InputError:
        pass
    pieces = tw.draw_pieces(np.random.default_rng(seed), n)
    name = f"tower-{n}-s{seed}-dense"
    prob = tmp / f"{name}.pddl"
    prob.write_text(tw.pddl_text(name, pieces, "hybrid bench lgp-end (pieces stacked in place)"))
    small = tw.generate_tower(3, seed)
    scn = tmp / "tables.yaml"
    scn.write_text(small.scene)
    geo = {k: b for k, b in geometry_from_scene(load_scene(scn)).items() if b.fixed}
    x, y = tw.SIDE_CENTER
    top = tw.TABLE_TOP
    for p in pieces:
        if p.shape == "box":
            sx, sy, sz = p.size
            geo[p.name] = Body.box(p.name, sx, sy, sz, (x, y, top + p.height / 2))
        else:
            geo[p.name] = Body.cylinder(p.name, p.size[0], p.size[1], (x, y, top + p.height / 2))
    return load_task(domain, prob), geo


def run(args: argparse.Namespace) -> list[dict]:
    import numpy as np

    from hybrid.errors import InputError
    from hybrid.komo.front import Algorithm, choose
    from hybrid.lgp.default import rollout_state
    from hybrid.lgp.level1.solve import Level1Options, solve_end_state
    from hybrid.objectives import get_objective

    if any(n < 1 for n in args.objects) or args.instances < 1:
        raise InputError("--objects and --instances must be positive", field="--objects")
    if args.repeats < 1:
        raise InputError("--repeats must be at least 1", field="--repeats")
    domain = Path(__file__).resolve().parents[2] / "pddl" / "tower" / "domain.pddl"
    objective = get_objective("tower")
    # None: no override, the front door chooses (the table names its choice)
    methods: list[str | None] = list(getattr(args, "method", None) or [None])
    starts = [(f"{m}/{s[0]}" if len(methods) > 1 else s[0], s[1], s[2], m)
              for m in methods for s in STARTS if s[0] in args.starts]
    chosen: set[str] = set()  # what the front door picked for the end states without an override
    rows = []
    pooled: dict[str, list] = {s[0]: [] for s in starts}  # (objects, result, wall, placed, best)
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.objects:
            k_total = args.end_states or (24 if n <= 30 else 12 if n <= 60 else 6)
            per_inst = max(1, -(-k_total // args.instances))
            rng = np.random.default_rng(args.seed + n)  # the rollouts only
            # random starts draw from their own stream, so the end states do not depend
            # on which starts (or methods) are compared
            start_rng = np.random.default_rng([args.seed, n, 1])
            rec: dict[Any, list[Any]] = {s[0]: [] for s in starts}
            placed: list[Any] = []
            for inst in range(args.instances):
                task, geo = instance(n, args.seed + inst, Path(tmp), domain)
                for _ in range(per_inst):
                    if len(placed) >= k_total:
                        break
                    plan = full_rollout(task, rng, 2 * n + 2, geo if args.level_rollouts else None)
                    ks = task.kinematics(rollout_state(task, plan))
                    placed.append(len(ks.movable))
                    if None in methods:
                        chosen.add(choose(objective.build(ks, geo)).value)
                    for name, ws, start, method in starts:
                        options = Level1Options(algorithm=Algorithm(method) if method else None,
                                                warm_start=ws, start=start,
                                                precision=args.precision, seed=int(start_rng.integers(1 << 30)))
                        wall = np.inf
                        for _ in range(args.repeats):
                            t0 = time.perf_counter()
                            res = solve_end_state(ks, geo, objective, options)
                            wall = min(wall, time.perf_counter() - t0)
                        rec[name].append((res, wall))
            best = []
            for j in range(len(placed)):
                fs = [rec[s[0]][j][0].cost for s in starts if rec[s[0]][j][0].feasible]
                best.append(min(fs) if fs else None)
            for name, _, _, method in starts:
                pooled[name] += [(n, r, w, k, b) for (r, w), k, b in zip(rec[name], placed, best)]
                rows.append(_row(n, method or "+".join(sorted(chosen)), name, rec[name], placed, best))
    # the bins of the author's 2015 data (median up to 30 objects, at 40-60,
    # near 100): the end states of every size in a bin pooled, when a bin holds several
    for label, lo, hi in BINS:
        for name, _, _, method in starts:
            sel = [e for e in pooled[name] if lo <= e[0] <= hi]
            if len({e[0] for e in sel}) > 1:
                rows.append(_row(label, method or "+".join(sorted(chosen)), name, [(e[1], e[2]) for e in sel],
                                 [e[3] for e in sel],
                                 [e[4] for e in sel]))
    return rows


BINS = (("10-30", 10, 30), ("40-60", 40, 60), ("80-120", 80, 120))


def _row(objects: int | str, method: str, name: str, items: list, placed: list, best: list) -> dict:
    """One table row over end states ``items`` = [(EndStateResult, wall s)]."""
    import numpy as np

    opt = [(r, w) for r, w in items if not r.status.startswith("infeasible: height")]
    times = np.array([w for _, w in opt]) if opt else np.array([np.nan])
    feas = [r for r, _ in items if r.feasible]
    wins = sum(1 for (r, _), b in zip(items, best) if b is not None and r.feasible and r.cost <= b + 1e-4)
    n_best = sum(1 for b in best if b is not None)
    return {
        "objects": objects, "end_states": len(items), "optimized": len(opt),
        "median_placed": float(np.median(placed)), "method": method,
        "warm_start": name.split("/")[-1],
        "median_time_s": float(np.median(times)),
        "p90_time_s": float(np.percentile(times, 90)),
        "feasible_frac": len(feas) / max(1, len(items)),
        "median_iterations": float(np.median([r.iterations for r, _ in opt])) if opt else None,
        "median_evaluations": float(np.median([r.evaluations for r, _ in opt])) if opt else None,
        "median_score": float(np.median([r.score for r in feas])) if feas else None,
        "best_frac": wins / n_best if n_best else None,
    }
