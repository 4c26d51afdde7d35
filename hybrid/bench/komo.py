"""`hybrid bench komo`: stack N cubes into a tower with the default robot.

Per N two rows: (a) keyframes only (one slice per phase, velocity costs, order 1),
(b) the full path (``--steps`` slices per phase, acceleration costs, order 2)
initialized by interpolating the keyframe solution (paper section 4.2). Times
(wall ``time_s`` and process CPU ``cpu_s``) are the median of ``--repeats`` solves of the same problem (problem building
and the initialization are not timed); feasibility is the strict
per-constraint rule (max |eq| <= 1e-3 and max ineq <= 1e-3). ``min_dist`` and
``contact_pen`` re-check collisions on the result without the feature's slot limit.

``--peer robotic`` also builds and solves the same tower in rai's C++ KOMO (the `robotic`
package, see :mod:`hybrid.bench._komo_robotic`) and fills the ``peer_*`` columns and
``ratio`` = our time / rai's time (rai's values: medians over its seeded repeats; ``peer_ok``:
in how many of them rai's own rule said feasible); without `robotic` it says so and runs without.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

DESCRIPTION = "KOMO keyframes and full paths for an N-cube tower (default robot)"
COLUMNS = ["objects", "level", "steps", "dim", "terms", "rows", "time_s", "cpu_s", "iterations",
           "evaluations", "max_eq", "max_ineq", "feasible", "min_dist", "contact_pen", "status",
           "peer_time_s", "peer_eq", "peer_ineq", "peer_sum_eq", "peer_feasible", "peer_ok", "ratio"]
DEFAULT_OBJECTS = [1, 2, 4, 8, 16, 25, 32]
QUICK_OBJECTS = [1, 2, 4]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--objects", type=int, nargs="+", metavar="N", help=f"tower sizes (default {DEFAULT_OBJECTS})")
    p.add_argument("--quick", action="store_true", help=f"only {QUICK_OBJECTS}, one repeat")
    p.add_argument("--repeats", type=int, default=3, help="solves per row; the median time is reported")
    p.add_argument("--steps", type=int, default=20, help="path slices per phase (default 20)")
    p.add_argument("--levels", nargs="+", choices=["keyframes", "path"], default=["keyframes", "path"])
    p.add_argument("--peer", choices=["robotic"], help="also solve each row with this KOMO (robotic: rai's "
                   "C++ KOMO on a floating-gripper tower) and print the time ratio; skipped if not installed")
    p.add_argument("--peer-repeats", type=int, metavar="K", help="solves per peer row (default: --repeats)")


def _timed(solve, nlp, opts, repeats: int) -> tuple[list, list[float]]:
    """Solve ``repeats`` times; also record process CPU time, which a loaded shared
    machine distorts far less than wall time."""
    out, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        out.append(solve(nlp, options=opts))
        cpu.append(time.process_time() - c0)
    return out, cpu


def _row(n_obj, level, mp, nlp, results, cpu) -> dict:
    import numpy as np

    r = results[-1]
    X = r.x.reshape(mp.problem.T, -1)
    dmin, cmin = mp.collisions.clearance(X, np.arange(mp.problem.T))
    return {
        "objects": n_obj, "level": level, "steps": mp.problem.T, "dim": nlp.dim,
        "terms": len(mp.problem.terms), "rows": int(nlp.types.size),
        "time_s": statistics.median(x.time_s for x in results),
        "cpu_s": statistics.median(cpu),
        "iterations": r.iterations, "evaluations": r.evaluations,
        "max_eq": r.max_eq, "max_ineq": r.max_ineq, "feasible": r.feasible,
        # independent check of the result at the slices: min signed distance (m, capped at the
        # margin) over robot/held-object pairs, and the deepest overlap with a supporter (<= 0)
        "min_dist": dmin, "contact_pen": min(0.0, cmin) if np.isfinite(cmin) else 0.0,
        "status": r.status,
    }


def _peer(args: argparse.Namespace):
    """The `robotic` module when ``--peer robotic`` was asked for and it imports, else None
    (after one line on stderr saying why it is skipped and how to install it)."""
    if getattr(args, "peer", None) != "robotic":
        return None
    from hybrid.bench._komo_robotic import INSTALL_HINT, load_robotic

    ry, why = load_robotic()
    if ry is None:
        print(f"peer robotic skipped: cannot import robotic ({why}); install it with: {INSTALL_HINT}",
              file=sys.stderr)
    return ry


def _solve_peer(tower, steps: int, order: int, repeats: int, waypoints=None):
    """(result, status): a rai failure (its CHECKs raise RuntimeError) costs one row's peer
    columns, not the benchmark."""
    try:
        return tower.solve(steps, order, repeats, waypoints), "ok"
    except RuntimeError as err:
        return None, f"rai error: {str(err).splitlines()[0] if str(err) else type(err).__name__}"


def run(args: argparse.Namespace) -> list[dict]:
    from hybrid.errors import InputError
    from hybrid.komo.kin import default_chain
    from hybrid.motion.manip import KEYFRAME_OPTIONS, KOMO_OPTIONS, build, interpolate_keyframes, keyframe_guess
    from hybrid.komo.solver import solve
    from hybrid.bench._tower_scene import tower_task

    objects = args.objects or (QUICK_OBJECTS if args.quick else DEFAULT_OBJECTS)
    repeats = 1 if args.quick else args.repeats
    peer_repeats = getattr(args, "peer_repeats", None)
    peer_repeats = repeats if peer_repeats is None else peer_repeats
    if any(n < 1 for n in objects) or repeats < 1 or args.steps < 2 or peer_repeats < 1:
        raise InputError("--objects must be >= 1, --repeats >= 1, --peer-repeats >= 1 and --steps >= 2",
                         field="--objects")
    from hybrid.bench._komo_robotic import RaiTower, peer_columns

    ry = _peer(args)
    chain = default_chain()
    opts = KOMO_OPTIONS
    rows = []
    for n_obj in objects:
        bodies, ops = tower_task(n_obj)
        start = chain.home.copy()
        kf = build(chain, bodies, ops, start, steps=1, order=1, x_init=keyframe_guess(chain, bodies, ops, start))
        nlp = kf.problem.nlp()
        res, cpu = _timed(solve, nlp, KEYFRAME_OPTIONS, repeats)  # level 2's settings
        # rai solves its own keyframes whenever it runs: they initialize its path
        tower = RaiTower(ry, n_obj) if ry is not None else None
        kf_repeats = peer_repeats if "keyframes" in args.levels else 1  # only the path's start
        pk, pk_status = _solve_peer(tower, 1, 1, kf_repeats) if tower else (None, None)
        if "keyframes" in args.levels:
            row = _row(n_obj, "keyframes", kf, nlp, res, cpu)
            rows.append(row | peer_columns(row["time_s"], pk, pk_status))
        if "path" in args.levels:
            S = args.steps
            x0 = interpolate_keyframes(res[-1].x.reshape(2 * n_obj, -1), start, S)
            mp = build(chain, bodies, ops, start, steps=S, order=2, x_init=x0)
            pn = mp.problem.nlp()
            pres, pcpu = _timed(solve, pn, opts, repeats)
            row = _row(n_obj, "path", mp, pn, pres, pcpu)
            if tower is not None and pk is not None:
                pp, pp_status = _solve_peer(tower, S, 2, peer_repeats, pk.waypoints)
            else:
                pp, pp_status = None, (pk_status and "no rai keyframes to start from")
            rows.append(row | peer_columns(row["time_s"], pp, pp_status))
    return rows


