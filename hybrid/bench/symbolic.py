"""`hybrid bench symbolic`: grounding time and random-rollout throughput, tower domain.

Instances are written to a temporary folder (N pieces, 60% cylinders and 40%
boards as in the paper's experiment, all on the side table, all post pairs
ordered by ``lt``) so the benchmark needs nothing but the bundled domain.
A rollout is a uniformly random walk of up to 2N actions from the initial
state (each piece is picked and placed at most once, so 2N is a full episode);
``rollout_time_s`` is the mean over the seeded rollouts, and
``time_2n_actions_s`` the time 2N steps take at the measured step rate, since
most random walks dead-end well before 2N.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

DESCRIPTION = "PDDL parse/ground time and random-rollout speed vs objects (tower domain)"
COLUMNS = ["objects", "ground_actions", "atoms", "parse_time_s", "ground_time_s",
           "rollout_time_s", "rollout_steps", "steps_per_s", "time_2n_actions_s",
           "cpu_2n_actions_s"]

DOMAIN = Path(__file__).resolve().parents[2] / "pddl" / "tower" / "domain.pddl"


def tower_problem_text(n: int, name: str | None = None) -> str:
    """A tower problem with n pieces: round(0.6 n) cylinders c1.., the rest boards b1.."""
    n_cyl = round(0.6 * n)
    cyl = [f"c{i}" for i in range(1, n_cyl + 1)]
    boards = [f"b{i}" for i in range(1, n - n_cyl + 1)]
    lt = " ".join(f"(lt {p} {q})" for i, p in enumerate(cyl) for q in cyl[i + 1:])
    on = " ".join(f"(on {x} side)" for x in cyl + boards)
    objs = "side target - table\n            " + " ".join(cyl) + " - cylinder"
    if boards:
        objs += "\n            " + " ".join(boards) + " - board"
    return (f"(define (problem {name or f'tower-bench-{n}'})\n  (:domain tower)\n"
            f"  (:objects {objs})\n  (:init (handempty) (build-on target)\n    {on}\n    {lt})\n"
            f"  (:goal (handempty)))\n")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--objects", type=int, nargs="+", default=[10, 20, 40, 100],
                        metavar="N", help="numbers of pieces (default: 10 20 40 100)")
    parser.add_argument("--rollouts", type=int, default=200, help="random rollouts per size")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> list[dict]:
    import numpy as np

    from hybrid.errors import InputError
    from hybrid.symbolic import load_task

    if args.rollouts < 1 or any(n < 1 for n in args.objects):
        raise InputError("--objects and --rollouts must be positive", field="--objects")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.objects:
            prob = Path(tmp) / f"tower-{n}.pddl"
            prob.write_text(tower_problem_text(n))
            task = load_task(DOMAIN, prob)
            rng = np.random.default_rng(args.seed)
            steps = 0
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(args.rollouts):
                steps += len(task.rollout(rng, 2 * n).actions)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            rows.append({
                "objects": n,
                "ground_actions": task.num_actions,
                "atoms": task.num_atoms,
                "parse_time_s": task.parse_time_s,
                "ground_time_s": task.ground_time_s,
                "rollout_time_s": dt / args.rollouts,
                "rollout_steps": steps / args.rollouts,
                "steps_per_s": steps / dt if dt > 0 else float("inf"),
                # random walks dead-end early (a board picked before any post is
                # placed), so also report the cost of 2N steps at the measured rate
                "time_2n_actions_s": 2 * n * dt / max(steps, 1),
                # the same in CPU time: on a shared machine, wall time also counts waiting
                "cpu_2n_actions_s": 2 * n * cpu / max(steps, 1),
            })
    return rows
