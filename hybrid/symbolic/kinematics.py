"""The movable/support extension's meaning: a symbolic state -> a kinematic structure.

"State symbols define kinematics" (paper, section 3): the support relation gives
each placed object planar DOFs on its supporter(s), the grasp relation attaches
an object to the gripper, and movability marks whose placement is free in the
effective end space X*. This module holds the data type; the symbolic layer
computes it from a state (``Task.kinematics(state)``).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from dataclasses import dataclass, field
from functools import cached_property


@dataclass(frozen=True)
class KinematicStructure:
    """Support forest + held object + movable set of one symbolic state.

    ``supports[x]`` are the objects ``x`` rests on (sorted, possibly several: a
    board on two posts). Roots are objects resting on nothing (fixed tables, or
    a held object). Every name is a PDDL object name.
    """

    supports: Mapping[str, tuple[str, ...]]
    held: str | None
    movable: frozenset[str]
    fixed: frozenset[str]
    objects: tuple[str, ...] = field(default=())

    @cached_property
    def children(self) -> dict[str, tuple[str, ...]]:
        """supporter -> the objects resting on it (sorted)."""
        out: dict[str, list[str]] = {}
        for x, ys in self.supports.items():
            for y in ys:
                out.setdefault(y, []).append(x)
        return {k: tuple(sorted(v)) for k, v in out.items()}

    def supporters(self, x: str) -> tuple[str, ...]:
        return tuple(self.supports.get(x, ()))

    def above(self, x: str) -> tuple[str, ...]:
        """All objects transitively resting on ``x`` (sorted)."""
        seen: set[str] = set()
        stack = list(self.children.get(x, ()))
        while stack:
            y = stack.pop()
            if y not in seen:
                seen.add(y)
                stack.extend(self.children.get(y, ()))
        return tuple(sorted(seen))

    @cached_property
    def depth(self) -> dict[str, int]:
        """Depth in the support forest: a root is 1, each placement one deeper
        (the paper's h; with several supporters, one more than the deepest)."""
        memo: dict[str, int] = {}

        def d(x: str, guard: frozenset[str] = frozenset()) -> int:
            if x in memo:
                return memo[x]
            if x in guard:
                raise ValueError(f"support cycle through '{x}'")
            ys = self.supports.get(x, ())
            v = 1 if not ys else 1 + max(d(y, guard | {x}) for y in ys)
            memo[x] = v
            return v

        names = set(self.objects) | set(self.supports) | {y for ys in self.supports.values() for y in ys}
        return {x: d(x) for x in sorted(names)}

    @cached_property
    def order(self) -> tuple[str, ...]:
        """Objects sorted so every supporter comes before what it supports."""
        dep = self.depth
        return tuple(sorted(dep, key=lambda x: (dep[x], x)))

    def key(self) -> tuple:
        """Hashable identity: level 1 depends only on this (cache key)."""
        return (
            tuple(sorted((x, tuple(ys)) for x, ys in self.supports.items())),
            self.held,
            tuple(sorted(self.movable)),
        )

    def shape_key(self, classes: Mapping[str, Hashable]) -> tuple:
        """A key equal for structures that are the same up to exchanging objects of
        one class (``classes[x]``; an object without a class is only itself).

        Why: six identical posts spread over a tower are up to 6! structures to
        :meth:`key`, one end geometry. Search's best candidates were often such
        relabellings of one structure, so levels 2 and 3 tried one geometry five
        times and, when it failed there, had nothing else to fall back on.

        The key is the multiset of each object's two unfolded trees (its class with
        its supporters' trees below it, and with its children's trees above it) plus
        the held object's class. Relabelled structures always get equal keys. It is
        exact for support trees (the children-side tree of a root is their AHU
        encoding); with boards on several posts it is an invariant, which tells
        apart every pair the tests build. A false match could only drop a candidate
        from search's top-k list, never change a plan's result."""
        def cls(x: str) -> str:  # (strings, so that any two keys sort)
            c = classes.get(x)
            return "o:" + x if c is None else "c:" + repr(c)

        order = self.order
        up: dict[str, tuple] = {}
        for x in order:  # supporters first
            up[x] = (cls(x), tuple(sorted(up[y] for y in self.supports.get(x, ()))))
        down: dict[str, tuple] = {}
        kids = self.children
        for x in reversed(order):
            down[x] = (cls(x), tuple(sorted(down[y] for y in kids.get(x, ()))))
        return (tuple(sorted((up[x], down[x]) for x in order)),
                None if self.held is None else cls(self.held))
