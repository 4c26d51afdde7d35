"""The NLP contract shared by every optimization level.

An NLP is ``evaluate(x) -> (phi, J)``: one residual vector and ONE sparse
Jacobian for all terms, plus a per-row term type. This is the rai contract
(features typed sos / eq / ineq), kept as plain data so a solver is just an
adapter over it (cvxpy's Problem/solver split):

- rows with ``SOS`` contribute ``phi_i**2`` to the cost,
- rows with ``EQ`` are constraints ``phi_i == 0``,
- rows with ``INEQ`` are constraints ``phi_i <= 0``.

Level 1 (end space), level 2 (keyframes) and level 3 (full path) all produce
objects satisfying :class:`NLP`; :func:`hybrid.komo.solver.solve` solves any of them.

Optional methods a solver uses when the NLP's class defines them (level 1's psi
does; see :mod:`hybrid.komo.sqp`): ``evaluate_dense(x[, out]) -> (phi, J as a
dense array)`` for small NLPs (``out``, when accepted, is a buffer reused across
calls), and ``curvature(x, w) -> (dim, dim) PSD array``, an
approximation of ``sum_i w_i Hess(phi_i)`` for multipliers ``w >= 0`` (the
constraints' part of the Lagrangian's Hessian).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

SOS = 0
EQ = 1
INEQ = 2
TERM_NAMES = {SOS: "sos", EQ: "eq", INEQ: "ineq"}


@runtime_checkable
class NLP(Protocol):
    """A nonlinear program in sos/eq/ineq form."""

    @property
    def dim(self) -> int:
        """Number of decision variables."""
        ...

    @property
    def types(self) -> np.ndarray:
        """int8 array, one entry per residual row: SOS, EQ or INEQ."""
        ...

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Residuals phi(x) (len = len(types)) and their Jacobian (rows x dim, CSR)."""
        ...

    def initial(self) -> np.ndarray:
        """A starting point."""
        ...


@dataclass
class Tolerances:
    """Per-constraint feasibility tolerances: a solve is feasible iff both hold."""

    eq: float = 1e-3
    ineq: float = 1e-3


@dataclass
class SolveResult:
    """What every solve reports. ``feasible`` is judged by :class:`Tolerances`,
    and an infeasible result must never be presented as a solution."""

    x: np.ndarray
    feasible: bool
    sos: float  # sum of squares of SOS rows at x
    max_eq: float  # max |phi_i| over EQ rows (0 if none)
    max_ineq: float  # max(0, phi_i) over INEQ rows (0 if none)
    iterations: int  # inner (Gauss-Newton) iterations, summed over outer loops
    outer_iterations: int
    evaluations: int  # calls of nlp.evaluate
    time_s: float
    status: str = ""  # 'converged', 'max-iterations', 'numerical-fault: ...', ...
    history: list[dict] = field(default_factory=list)  # per outer iteration: sos, max_eq, max_ineq


def violations(phi: np.ndarray, types: np.ndarray) -> tuple[float, float, float]:
    """(sos, max |eq|, max ineq violation) of a residual vector."""
    s = phi[types == SOS]
    e = phi[types == EQ]
    g = phi[types == INEQ]
    sos = float(s @ s) if s.size else 0.0
    max_eq = float(np.abs(e).max()) if e.size else 0.0
    max_ineq = float(max(0.0, g.max())) if g.size else 0.0
    return sos, max_eq, max_ineq
