"""Plain PDDL (no geometry) through hybrid's API and through unified-planning.

    python examples/blocksworld.py
"""

from __future__ import annotations

from pathlib import Path

from unified_planning.io import PDDLReader
from unified_planning.shortcuts import OneshotPlanner, PlanValidator, get_environment

import hybrid
import hybrid.up_engine

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "pddl/blocksworld/domain.pddl"
PROBLEM = ROOT / "pddl/blocksworld/blocks-4.pddl"


def main() -> tuple[list[str], int]:
    # 1. hybrid's own API: best-first search with h_ff, no scene
    problem = hybrid.load(DOMAIN, PROBLEM)
    solution = hybrid.plan(problem, search="best-first")
    check = hybrid.validate(DOMAIN, PROBLEM, solution.to_json())
    print(f"hybrid API: {len(solution.plan)} actions, valid {check.valid}")
    for a in solution.plan:
        print("  ", a)

    # 2. the same planner as a unified-planning engine
    get_environment().credits_stream = None
    hybrid.up_engine.register()
    up_problem = PDDLReader().parse_problem(str(DOMAIN), str(PROBLEM))
    with OneshotPlanner(name="hybrid") as planner:
        result = planner.solve(up_problem)
    with PlanValidator(name="sequential_plan_validator") as validator:
        status = validator.validate(up_problem, result.plan).status
    print(f"unified-planning OneshotPlanner('hybrid'): {len(result.plan.actions)} actions, {status.name}")
    return solution.plan, len(result.plan.actions)


if __name__ == "__main__":
    main()
