"""The geometric backend of LGP: level 1 (end space), 2 (keyframes), 3 (path).

Public names: :class:`Backend` (the Protocol search talks to), the result
types, :class:`DefaultBackend` (KOMO), :class:`SymbolicBackend` (plain PDDL),
:func:`solve_end_state` and :class:`Level1Options` (level 1, all of it in
:mod:`hybrid.lgp.level1`).
"""

from __future__ import annotations

from hybrid.lgp.backend import Backend, EndStateResult, KeyframesResult, LevelResult, PathResult

__all__ = [
    "Backend",
    "DefaultBackend",
    "EndStateResult",
    "KeyframesResult",
    "Level1Options",
    "LevelResult",
    "PathResult",
    "SymbolicBackend",
    "solve_end_state",
]


def __getattr__(name: str):
    if name in ("DefaultBackend", "SymbolicBackend"):
        from hybrid.lgp import default

        return getattr(default, name)
    if name in ("Level1Options", "solve_end_state"):
        from hybrid.lgp.level1 import solve

        return getattr(solve, name)
    raise AttributeError(f"module 'hybrid.lgp' has no attribute '{name}'")
