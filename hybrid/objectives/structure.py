"""The base of objectives whose psi is the stable-structure block set (tower, goal).

Both build the same psi (:func:`hybrid.lgp.level1.stable.stable_structure_blocks`:
supports, spread and centring, separation, static stability) and refuse the same
packings; they differ only in the reward and in the reward's options, so a
subclass names its options dataclass (``Params``) and defines :meth:`reward`.
"""

from __future__ import annotations

from typing import Any, ClassVar

from hybrid.lgp.level1.blocks import Block
from hybrid.lgp.level1.space import EndSpace
from hybrid.lgp.level1.stable import StructureParams, packing_conflicts, stable_structure_blocks
from hybrid.objectives.base import Objective


class StableStructureObjective(Objective):
    """psi = the stable-structure blocks; options: any field of ``Params``."""

    Params: ClassVar[type[StructureParams]] = StructureParams

    def __init__(self, **options: Any):
        from hybrid.objectives.registry import parse_params

        self.params = parse_params(self.Params, options, self.name)

    def blocks(self, space: EndSpace) -> list[Block]:
        return stable_structure_blocks(space, self.params)

    def precheck(self, space: EndSpace) -> str | None:
        """A structural reason why psi's constraints cannot hold (None: maybe they can)."""
        bad = packing_conflicts(space, self.params.separation)
        return "; ".join(bad[:3]) if bad else None
