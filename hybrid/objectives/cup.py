"""``cup-height``: put the cup as high as possible (the paper's introduction).

Heights in the end space follow from contact, so the cup's final height is a
function of the structure alone: the reward is ``height_weight * z_base`` with
z_base the cup's underside in the world frame (its initial height when it was
never placed). The NLP only has to certify that the structure carrying the
cup stands: the stable-structure blocks (:mod:`hybrid.lgp.level1.stable`: support
inequalities, centring and spread terms, non-penetration and balance; so f
still prefers well-spread supports). An end state whose
cup is in the gripper is not admissible: the cup must rest, not be held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hybrid.errors import InputError
from hybrid.lgp.level1.blocks import Block
from hybrid.lgp.level1.geometry import Geometry
from hybrid.lgp.level1.space import EndSpace
from hybrid.lgp.level1.stable import StructureParams, packing_conflicts, stable_structure_blocks
from hybrid.objectives.base import Objective
from hybrid.symbolic.kinematics import KinematicStructure


@dataclass
class CupParams:
    cup: str = ""  # object name; default: the one object with shape 'cup' (or named 'cup')
    height_weight: float = 10.0  # reward per metre of the cup's base height
    stability: bool = True  # add the stable structure's spread/centring sos terms


class CupHeightObjective(Objective):
    name = "cup-height"

    def __init__(self, **options: Any):
        from hybrid.objectives.registry import parse_params

        self.params = parse_params(CupParams, options, self.name)

    def cup_name(self, geometry: Geometry) -> str:
        if self.params.cup:
            if self.params.cup not in geometry:
                raise InputError(f"objective 'cup-height': no object '{self.params.cup}' in the scene",
                                 field="objective-opt cup")
            return self.params.cup
        cups = sorted(n for n, b in geometry.items() if b.shape == "cup")
        if len(cups) == 1:
            return cups[0]
        if not cups and "cup" in geometry:
            return "cup"
        raise InputError(
            f"objective 'cup-height' needs exactly one cup, found {cups or 'none'}; "
            "name it with --objective-opt cup=NAME", field="objective-opt cup")

    def admissible(self, structure: KinematicStructure, geometry: Geometry) -> str | None:
        """Why this end state cannot count (None when it can)."""
        cup = self.cup_name(geometry)
        if structure.held == cup:
            return f"the cup '{cup}' is held, not resting"
        return None

    def blocks(self, space: EndSpace) -> list[Block]:
        sp = StructureParams()
        if not self.params.stability:
            sp.spread_below = sp.center_below = sp.spread_above = 0.0
            sp.center_above = sp.align_single = 0.0
        return stable_structure_blocks(space, sp)

    def precheck(self, space: EndSpace) -> str | None:
        bad = packing_conflicts(space)
        return "; ".join(bad[:3]) if bad else None

    def reward(self, structure: KinematicStructure, space: EndSpace | None = None) -> float:
        if space is None or space.geometry is None:
            raise ValueError("cup-height needs the end space (with geometry) to compute its reward")
        cup = self.cup_name(space.geometry)
        if structure.held == cup:
            return float("-inf")
        if cup in space.index:
            z = space.base_height(space.index[cup])
        else:
            b = space.geometry[cup]
            z = b.position[2] - 0.5 * b.height
        return self.params.height_weight * float(z)
