"""KOMO: k-order motion optimization on scipy.sparse (paper section 4.2).

- :mod:`hybrid.komo.nlp`: the NLP contract (``evaluate(x) -> (phi, J)``, SOS/EQ/INEQ rows;
  optional abilities declared through ``NLPBase``);
- :func:`solve` (:mod:`hybrid.komo.front`): the one front door, which picks the solver
  from what the NLP declares: :mod:`hybrid.komo.solver` (Augmented Lagrangian +
  Gauss-Newton, banded Cholesky when the Jacobian is banded, :mod:`hybrid.komo.linsolve`)
  or :mod:`hybrid.komo.sqp` (trust-region SQP, level 1's psi);
- :mod:`hybrid.komo.problem`: a KOMO problem as pure data (terms over time slices)
  and its vectorized NLP adapter;
- :mod:`hybrid.komo.features`, :mod:`hybrid.komo.world_features`,
  :mod:`hybrid.komo.collisions`: joint, kinematic and collision features;
- :mod:`hybrid.komo.kin`: batched FK with the virtual 6-DoF manipulation frame;

Nothing is imported eagerly: ``import hybrid.komo`` stays cheap (fcl loads on first use).
"""

from __future__ import annotations

from typing import Any

_LAZY = {
    "solve": "hybrid.komo.front",
    "choose": "hybrid.komo.front",
    "Algorithm": "hybrid.komo.front",
    "SolveOptions": "hybrid.komo.front",
    "SolverOptions": "hybrid.komo.solver",
    "SQPOptions": "hybrid.komo.sqp",
    "NLPBase": "hybrid.komo.nlp",
    "abilities": "hybrid.komo.nlp",
    "KOMOProblem": "hybrid.komo.problem",
    "Term": "hybrid.komo.problem",
    "NLP": "hybrid.komo.nlp",
    "SolveResult": "hybrid.komo.nlp",
    "Tolerances": "hybrid.komo.nlp",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'hybrid.komo' has no attribute '{name}'")
    import importlib

    return getattr(importlib.import_module(mod), name)
