"""The tower objective psi(x(T)) of Toussaint (IJCAI 2015), appendix A.

psi is the stable-structure block set (:mod:`hybrid.lgp.level1.stable`: support
areas, spread and centring terms in the author's 2015 code's order, and, ours,
non-penetration of objects at overlapping heights and static stability;
``stability=false`` gives the paper's psi exactly).

Reward r = 10 h + S: h the depth of the highest piece (table = 1, each
placement one deeper), S = sum of 0.2 n^2 over placed objects with n supporters.
Score = r - f, f the sum of squares at the optimum. Only the build structure
counts (movable objects and what they rest on); pieces never placed are ignored.
"""

from __future__ import annotations

from dataclasses import dataclass

from hybrid.lgp.level1.space import EndSpace
from hybrid.lgp.level1.stable import StructureParams
from hybrid.objectives.structure import StableStructureObjective
from hybrid.symbolic.kinematics import KinematicStructure


@dataclass
class TowerParams(StructureParams):
    """The stable structure's weights and switches plus the reward's."""

    height_weight: float = 10.0
    support_weight: float = 0.2


def tower_reward(structure: KinematicStructure, space: EndSpace | None = None,
                 height_weight: float = 10.0, support_weight: float = 0.2) -> float:
    """r = 10 h + S over the build structure (see the module docstring); 0 when
    nothing is placed."""
    held = structure.held
    placed = set(structure.movable) - ({held} if held else set())
    if not placed:
        return 0.0
    if space is not None and len(space.depth) == space.n:  # the space's own depths: the same
        depth = dict(zip(space.names, space.depth))  # numbers, without the structure's recursion
    else:
        depth = structure.depth
    h = max(depth[x] for x in placed)
    # the squares summed as integers, then weighted once: a float sum over a set made
    # the last digit depend on the set's order (PYTHONHASHSEED)
    S = support_weight * sum(len(structure.supporters(x)) ** 2 for x in placed)
    return height_weight * h + S


class TowerObjective(StableStructureObjective):
    """Highest stable tower: ``tower`` in the ``hybrid.objectives`` group.

    Options (``--objective-opt key=value``): any field of :class:`TowerParams`.
    """

    name = "tower"
    Params = TowerParams
    params: TowerParams

    def reward(self, structure: KinematicStructure, space: EndSpace | None = None) -> float:
        return tower_reward(structure, space, self.params.height_weight, self.params.support_weight)
