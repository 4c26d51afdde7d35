"""A custom objective plugin: "wide" — as many pieces as possible standing
directly on the target table, each stably placed.

An objective subclasses :class:`hybrid.objectives.base.Objective` and defines
``reward(structure, space)`` (r; level 1 reports r - f); its psi is ``blocks(space)``
(default: none). Here :class:`hybrid.objectives.structure.StableStructureObjective`
gives the stable-structure blocks (supports, separation, static stability) that the
tower and goal objectives use, so only the reward is new. Register it explicitly, as
below, or from your own package's ``pyproject.toml``::

    [project.entry-points."hybrid.objectives"]
    wide = "mypkg.objectives:WideObjective"

    python examples/custom_objective.py
"""

from __future__ import annotations

from pathlib import Path

import hybrid
from hybrid.objectives import default_registry
from hybrid.objectives.structure import StableStructureObjective

ROOT = Path(__file__).resolve().parents[1]


class WideObjective(StableStructureObjective):
    """Reward one point per piece resting directly on the target table."""

    name = "wide"

    def __init__(self, table: str = "target", **options):
        super().__init__(**options)
        self.table = table

    def reward(self, structure, space=None) -> float:
        return float(sum(1 for x, sups in structure.supports.items() if self.table in sups
                         and x in structure.movable))


def main() -> hybrid.Solution:
    default_registry().register("wide", WideObjective)
    problem = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-6-s0.pddl",
                          scene=ROOT / "geometry/tower-6-s0.yaml", objective="wide")
    solution = hybrid.plan(problem, search="beam", search_options=["width=4"], levels="end")
    print(solution.plan)
    print(f"objective {solution.objective:.3f}: {sum(a.startswith('(place-post-on-table') for a in solution.plan)}"
          " posts on the table")
    return solution


if __name__ == "__main__":
    main()
