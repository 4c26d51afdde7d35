"""Level 1 of LGP in one place: the end space, psi's blocks, psi as an NLP, starts, solve.

Why here, inside :mod:`hybrid.lgp` and not a top-level package: level 1 is the
first of the geometric backend's three levels (:class:`hybrid.lgp.backend.Backend`'s
``end_state``) and returns the backend's :class:`~hybrid.lgp.backend.EndStateResult`;
search reaches it only through that Protocol, and objective plugins
(:mod:`hybrid.objectives`) are written against its blocks. A package of its own
next to ``lgp`` would import ``lgp`` and be imported by it.

Following one skeleton through :meth:`hybrid.lgp.default.DefaultBackend.end_state`:
:mod:`.geometry` (footprints from the scene) -> :mod:`.space` (the end space X* of a
kinematic structure) -> the objective's blocks (:mod:`.blocks`, :mod:`.stability`,
:mod:`.stable`) -> :mod:`.psi` (one NLP, one sparse Jacobian) -> :mod:`.starts`
(and :mod:`.warmstart`) -> :func:`hybrid.komo.solve` -> :mod:`.solve`'s result.

Nothing is imported eagerly (names below load their module on first use).
"""

from __future__ import annotations

from typing import Any

_LAZY = {
    "Body": "geometry", "Geometry": "geometry", "geometry_from_scene": "geometry",
    "EndSpace": "space", "build_space": "space",
    "Block": "blocks", "PsiNLP": "psi",
    "StructureParams": "stable", "stable_structure_blocks": "stable", "packing_conflicts": "stable",
    "naive_start": "starts", "random_start": "starts", "untangle": "starts",
    "Level1Options": "solve", "solve_end_state": "solve",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'hybrid.lgp.level1' has no attribute '{name}'")
    import importlib

    return getattr(importlib.import_module(f"hybrid.lgp.level1.{mod}"), name)
