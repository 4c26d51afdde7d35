"""The base class of objective plugins: what writing an objective takes.

An objective says what a good end state is: a structural reward r (level 1
reports ``score = r - f``) and psi's term blocks over the end space, whose sum
of squares at the optimum is f and whose constraints must hold. Everything
else has a default here, so a plugin needs no level-1 internals:

- :meth:`blocks` (default: none, psi is a constant): usually
  :func:`hybrid.lgp.level1.stable.stable_structure_blocks` plus the objective's
  own blocks (subclasses of :class:`hybrid.lgp.level1.blocks.Block`);
- :meth:`build` (default: :class:`hybrid.lgp.level1.psi.PsiNLP` over those
  blocks), which gives the NLP its per-block ``terms`` and its constraint
  ``curvature`` (from the blocks that declare one) for free;
- :meth:`admissible` and :meth:`precheck` (default: no objection): reject an end
  state before anything is built, or from the end space's index arrays;
- :meth:`reward`: the one method without a default.

Options arrive as keyword arguments of the constructor (strings from the CLI's
``--objective-opt key=value``; :func:`hybrid.objectives.registry.parse_params`
converts them into a dataclass).
"""

from __future__ import annotations

from typing import ClassVar

from hybrid.lgp.level1.blocks import Block
from hybrid.lgp.level1.geometry import Geometry
from hybrid.lgp.level1.psi import PsiNLP
from hybrid.lgp.level1.space import EndSpace, build_space
from hybrid.symbolic.kinematics import KinematicStructure


class Objective:
    """An objective psi(x(T)) with reward r; subclass it and override what differs."""

    name: ClassVar[str] = ""

    def admissible(self, structure: KinematicStructure, geometry: Geometry) -> str | None:
        """Why this end state cannot count (e.g. the cup is held); None when it can."""
        return None

    def precheck(self, space: EndSpace) -> str | None:
        """A structural proof that psi's constraints cannot hold (None: maybe they can)."""
        return None

    def blocks(self, space: EndSpace) -> list[Block]:
        """psi's term blocks over ``space``."""
        return []

    def build(self, structure: KinematicStructure, geometry: Geometry,
              space: EndSpace | None = None) -> PsiNLP:
        """psi of ``structure`` as an NLP over ``space`` (built when None)."""
        sp_ = space if space is not None else build_space(structure, geometry)
        return PsiNLP(sp_, self.blocks(sp_))

    def reward(self, structure: KinematicStructure, space: EndSpace | None = None) -> float:
        """Structural reward r (score = r - f)."""
        raise NotImplementedError(f"objective '{self.name}' defines no reward")
