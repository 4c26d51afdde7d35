"""Plan the bundled 6-object tower through the API and record the run for rerun.

    python examples/tower_rerun.py --out out/ [--rollouts 60] [--levels path]
    rerun out/tower.rrd

The recording holds the static scene, one "search" step per level-1 evaluation
(the candidate's actions, its end state, score and best-so-far), the keyframes
and the full path as their own timelines.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import hybrid
from hybrid.io import atomic_write_json
from hybrid.viz.rerun_log import ObservedBackend, RerunLogger, run_ids

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out", help="directory for tower.rrd and tower.json")
    ap.add_argument("--rollouts", type=int, default=60)
    ap.add_argument("--levels", default="path", choices=("end", "keyframes", "path"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    problem = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-6-s0.pddl",
                          scene=ROOT / "geometry/tower-6-s0.yaml")
    app, rec = run_ids("tower-6-s0", args.seed)  # names the problem; unique per run
    logger = RerunLogger(out / "tower.rrd", application_id=app, recording_id=rec, task=problem.task)
    logger.log_scene(problem.scene)
    backend = ObservedBackend(problem.backend(), logger)  # sees every end state
    solution = hybrid.plan(problem, search="mcts", search_options=[f"rollouts={args.rollouts}"],
                           seed=args.seed, levels=args.levels, backend=backend, observers=[logger])
    logger.log_solution(solution)
    logger.close()
    report = solution.to_json()
    atomic_write_json(out / "tower.json", report)
    print(f"{len(solution.plan)} actions, objective {solution.objective:.3f}, "
          f"feasible {solution.feasible}; wrote {out / 'tower.rrd'}")
    return report


if __name__ == "__main__":
    main()
