"""A Franka Panda from its URDF (the robots extra): blocks-4 on a table, and tower-6-s0
and tower-12-s0 from the default robot's planar base and lift, and a side grasp under a
shelf board. Each plans to a full path and is validated with the robot's links checked
against every object and each other.

    pip install -e ".[robots]"
    python examples/panda.py [--demo table|mobile|mobile-12|shelf|both|all]

The same from the command line:

    hybrid plan pddl/blocksworld/domain.pddl pddl/blocksworld/blocks-4.pddl \\
        --scene geometry/panda-blocks-4.yaml --levels path --json out/panda-blocks-4.json
    hybrid validate pddl/blocksworld/domain.pddl pddl/blocksworld/blocks-4.pddl out/panda-blocks-4.json
    hybrid plan pddl/tower/domain.pddl pddl/tower/tower-12-s0.pddl --scene geometry/panda-tower-12-s0.yaml \\
        --levels path --time-limit 240 --json out/panda-tower-12.json
    hybrid validate pddl/tower/domain.pddl pddl/tower/tower-12-s0.pddl out/panda-tower-12.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import hybrid

ROOT = Path(__file__).resolve().parents[1]
DEMOS = {
    # a Panda fixed at the edge of a small table reverses a stack of four 5 cm blocks
    "table": ("pddl/blocksworld/domain.pddl", "pddl/blocksworld/blocks-4.pddl", "geometry/panda-blocks-4.yaml"),
    # a Panda on a planar base and lift builds the paper's tower of six objects
    "mobile": ("pddl/tower/domain.pddl", "pddl/tower/tower-6-s0.pddl", "geometry/panda-tower-6-s0.yaml"),
    # ... and tower-12-s0 (24 actions; about 90 s of planning, MCTS with a 240 s limit)
    "mobile-12": ("pddl/tower/domain.pddl", "pddl/tower/tower-12-s0.pddl", "geometry/panda-tower-12-s0.yaml"),
    # a Panda on a table side-grasps a box under a low shelf board, its fingers across two faces
    "shelf": ("pddl/shelf/domain.pddl", "pddl/shelf/shelf-obstacle.pddl", "geometry/panda-shelf.yaml"),
}
BOTH = ("table", "mobile")  # the quick ones


def run(name: str) -> dict:
    domain, problem, scene = (ROOT / p for p in DEMOS[name])
    prob = hybrid.load(domain, problem, scene)
    sol = hybrid.plan(prob, levels="path", **({"time_limit": 240.0} if name == "mobile-12" else {}))
    report = sol.to_json()
    check = hybrid.validate(domain, problem, report, scene)
    path = check.checks.get("path", {})
    print(f"{name}: {len(sol.plan)} actions, path feasible {sol.feasible}, valid {check.valid}, "
          f"{path.get('configurations', 0)} configurations and {path.get('pairs_checked', 0)} link/object "
          "pairs checked")
    return {"feasible": bool(sol.feasible), "valid": bool(check.valid), "plan": list(sol.plan),
            "path_checks": path, "reasons": list(check.reasons)}


def main(argv: list[str] | None = None) -> dict[str, dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo", choices=[*DEMOS, "both", "all"], default="both",
                    help="both: table and mobile (default); all: also mobile-12 and shelf")
    args = ap.parse_args(argv)
    names = BOTH if args.demo == "both" else DEMOS if args.demo == "all" else [args.demo]
    return {n: run(n) for n in names}


if __name__ == "__main__":
    main()
