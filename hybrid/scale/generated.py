"""Instance generators by name, for ``hybrid sweep --instances NAME:N``.

Each generator is a plugin of the ``hybrid.instances`` group (:mod:`hybrid.plugins`):
a class with a ``name``, the bundled ``domain`` its problems are for (a path in
this checkout), an ``Options`` dataclass (the ``:key=value`` tail of a spec,
parsed by :func:`hybrid.plugins.parse_options`), ``instance_name`` (known
before generating, so a sweep can name and deduplicate its units without
building them) and ``generate(size, seed, options)`` returning an object with
``name``, ``pddl`` and ``scene`` texts. Generation itself lives in
:mod:`hybrid.world.tower` and :mod:`hybrid.world.generators`; these classes only
adapt it, so ``hybrid generate KIND`` and a sweep give byte-identical files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar


@dataclass(frozen=True)
class TowerOptions:
    blocks: float = field(default=0.0, metadata={
        "help": "probability that a piece is a block (cube); 0 = the paper's mix"})


@dataclass(frozen=True)
class CupOptions:
    blocks: float = field(default=0.25, metadata={
        "help": "probability that a support piece is a block (cube)"})


@dataclass(frozen=True)
class NoOptions:
    pass


class TowerGenerator:
    """``tower:N``: the paper's random towers (pddl/tower), N pieces."""

    name: ClassVar[str] = "tower"
    domain: ClassVar[str] = "pddl/tower/domain.pddl"
    Options: ClassVar[type] = TowerOptions

    def instance_name(self, size: int, seed: int, options: Any) -> str:
        suffix = f"-k{options.blocks:g}" if options.blocks > 0 else ""
        return f"tower-{size}-s{seed}{suffix}"

    def generate(self, size: int, seed: int, options: Any) -> Any:
        from hybrid.world.tower import generate_tower

        return generate_tower(size, seed, options.blocks)


class BlocksworldGenerator:
    """``blocksworld:N``: N cubes in random stacks, a different random goal."""

    name: ClassVar[str] = "blocksworld"
    domain: ClassVar[str] = "pddl/blocksworld/domain.pddl"
    Options: ClassVar[type] = NoOptions

    def instance_name(self, size: int, seed: int, options: Any) -> str:
        return f"blocks-gen-{size}-s{seed}"

    def generate(self, size: int, seed: int, options: Any) -> Any:
        from hybrid.world.generators import generate_blocksworld

        return generate_blocksworld(size, seed)


class CupGenerator:
    """``cup:N``: N support pieces and one cup on a table (objective cup-height)."""

    name: ClassVar[str] = "cup"
    domain: ClassVar[str] = "pddl/cup/domain.pddl"
    Options: ClassVar[type] = CupOptions

    def instance_name(self, size: int, seed: int, options: Any) -> str:
        suffix = f"-k{options.blocks:g}" if options.blocks != CupOptions.blocks else ""
        return f"cup-gen-{size}-s{seed}{suffix}"

    def generate(self, size: int, seed: int, options: Any) -> Any:
        from hybrid.world.generators import generate_cup

        return generate_cup(size, seed, options.blocks)
