"""A deterministic block-tower task for KOMO tests and ``hybrid bench komo``.

N cubes on a grid on the side table, to be stacked into one tower at the centre
of the target table (tables as in ``hybrid.world.tower``: tops at 0.6 m). Kept
deliberately simple and seedless: the benchmark measures the optimizer, so the
task must be the same on every run and reachable by the default robot for
N <= 32 (a 32-cube tower of 0.08 m cubes tops out at 3.16 m).
"""

from __future__ import annotations

import numpy as np

from hybrid.komo.collisions import Body
from hybrid.motion.manip import PickPlace

TABLE_TOP = 0.6
SIDE = Body("side", "box", (1.7, 2.5, 0.04), np.eye(3), np.array([-1.15, 0.0, 0.58]), fixed=True)
TARGET = Body("target", "box", (1.0, 1.0, 0.04), np.eye(3), np.array([0.6, 0.0, 0.58]), fixed=True)


def tower_task(n_objects: int, side: float = 0.08, spacing: float = 0.2) -> tuple[list[Body], list[PickPlace]]:
    """Bodies (tables first) and the pick-and-place sequence building the tower bottom-up."""
    cols = int(np.ceil(np.sqrt(n_objects)))
    i = np.arange(n_objects)
    x = -0.5 - spacing * (i // cols)
    y = spacing * ((i % cols) - (cols - 1) / 2)
    z = TABLE_TOP + side / 2
    cubes = [Body(f"b{j}", "box", (side, side, side), np.eye(3), np.array([x[j], y[j], z])) for j in range(n_objects)]
    ops = []
    below = "target"
    for j, c in enumerate(cubes):
        p = np.array([0.6, 0.0, TABLE_TOP + side * (j + 0.5)])
        ops.append(PickPlace(c.name, "side", below, np.eye(3), p))
        below = c.name
    return [SIDE, TARGET, *cubes], ops
