"""``cup-height``: put the cup as high as possible (the paper's introduction).

Heights in the end space follow from contact, so the cup's final height is a
function of the structure alone: the reward is ``height_weight * z_base`` with
z_base the cup's underside in the world frame (its initial height when it was
never placed). The NLP only has to certify that the structure carrying the
cup stands: the tower's support inequalities, centring and spread terms, and
non-penetration (so f still prefers well-spread supports). An end state whose
cup is in the gripper is not admissible: the cup must rest, not be held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hybrid.errors import InputError
from hybrid.objectives.geometry import Geometry
from hybrid.objectives.psi import PsiNLP
from hybrid.objectives.space import EndSpace, build_space
from hybrid.objectives.tower import TowerParams, tower_blocks
from hybrid.symbolic.kinematics import KinematicStructure


@dataclass
class CupParams:
    cup: str = ""  # object name; default: the one object with shape 'cup' (or named 'cup')
    height_weight: float = 10.0  # reward per metre of the cup's base height
    stability: bool = True  # add the tower's spread/centring sos terms


class CupHeightObjective:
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

    def build(self, structure: KinematicStructure, geometry: Geometry,
              space: EndSpace | None = None) -> PsiNLP:
        sp_ = space if space is not None else build_space(structure, geometry)
        tp = TowerParams()
        if not self.params.stability:
            tp.spread_below = tp.center_below = tp.spread_above = 0.0
            tp.center_above = tp.align_single = 0.0
        return PsiNLP(sp_, tower_blocks(sp_, tp))

    def precheck(self, space: EndSpace) -> str | None:
        from hybrid.objectives.tower import packing_conflicts

        bad = packing_conflicts(space)
        return "; ".join(bad[:3]) if bad else None

    def reward(self, structure: KinematicStructure, space: EndSpace | None = None) -> float:
        if space is None or space.geometry is None:
            raise ValueError("cup-height needs the end space (with geometry) to compute its reward")
        cup = self.cup_name(space.geometry)
        if structure.held == cup:
            return float("-inf")
        if cup in space.index:
            i = space.index[cup]
            z = space.P0[i, 2] - 0.5 * space.height[i]
        else:
            b = space.geometry[cup]
            z = b.position[2] - 0.5 * b.height
        return self.params.height_weight * float(z)
