"""The NLP contract shared by every optimization level.

An NLP is ``evaluate(x) -> (phi, J)``: one residual vector and ONE sparse
Jacobian for all terms, plus a per-row term type. This is the rai contract
(features typed sos / eq / ineq), kept as plain data so a solver is just an
adapter over it (cvxpy's Problem/solver split):

- rows with ``SOS`` contribute ``phi_i**2`` to the cost,
- rows with ``EQ`` are constraints ``phi_i == 0``,
- rows with ``INEQ`` are constraints ``phi_i <= 0``.

Level 1 (end space), level 2 (keyframes) and level 3 (full path) all produce
objects satisfying :class:`NLP`; :func:`hybrid.komo.solve` solves any of them.

Beyond the four required members an NLP may offer more, and says so by deriving
from :class:`NLPBase`, whose defaults mean "not offered": box ``bounds``, a
``block_size`` (time slices: a banded normal matrix), a ``kind`` label, a dense
``evaluate_dense(x, out=None)`` for small NLPs, the constraints' ``curvature(x, w)``
and per-term ``terms(x)``. Solvers read what an NLP offers from
:func:`abilities` (declared by its class, never looked up on the instance: a
wrapper that forwards attributes to an inner NLP but overrides ``evaluate``, for
fault injection or logging, must not be bypassed by a forwarded fast path).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Protocol, runtime_checkable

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


class NLPBase:
    """Defaults for the optional abilities of an :class:`NLP`; derive from it to offer one.

    A subclass that overrides ``evaluate_dense`` or ``curvature`` offers it (its class
    flag is set when the class is created; a class may also set the flag itself).
    ``evaluate_dense`` must accept ``out``: an (m, dim) buffer that the NLP may fill
    and return, or ignore."""

    #: ``(lo, hi)`` per variable, kept exactly by the solvers; None: unbounded
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    #: variables per time slice when the Jacobian couples only nearby slices (KOMO): the
    #: Gauss-Newton normal matrix is banded in blocks of this size; None: no such structure
    block_size: int | None = None
    #: a label of the problem's shape ('keyframes', 'path'; '' none), for reports and tuning
    kind: str = ""
    offers_dense: ClassVar[bool] = False
    offers_curvature: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        own = vars(cls)
        if "evaluate_dense" in own and "offers_dense" not in own:
            cls.offers_dense = True
        if "curvature" in own and "offers_curvature" not in own:
            cls.offers_curvature = True

    def evaluate_dense(self, x: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and the Jacobian as a dense array (default: ``evaluate``'s, densified)."""
        phi, J = self.evaluate(x)  # type: ignore[attr-defined]
        return np.asarray(phi, float), (J.toarray() if sp.issparse(J) else np.asarray(J, float))

    def curvature(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """A PSD approximation of ``sum_i w_i Hess(phi_i)`` for multipliers ``w >= 0``
        (the constraints' part of the Lagrangian's Hessian); default: none (zero)."""
        n = self.dim  # type: ignore[attr-defined]
        return np.zeros((n, n))

    def terms(self, x: np.ndarray) -> dict[str, float]:
        """Named parts of the solution for reports; default: the cost ``f`` alone."""
        phi, _ = self.evaluate(x)  # type: ignore[attr-defined]
        return {"f": violations(np.asarray(phi, float), np.asarray(self.types))[0]}  # type: ignore[attr-defined]


@dataclass(frozen=True)
class Abilities:
    """What one NLP offers beyond the contract (see :class:`NLPBase`)."""

    dense: bool = False
    curvature: bool = False
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    block_size: int | None = None
    kind: str = ""


_NONE = Abilities()


def abilities(nlp: object) -> Abilities:
    """The optional abilities ``nlp`` declares: its class's flags when it derives from
    :class:`NLPBase`, none otherwise (a plain object with the four required members)."""
    if not isinstance(nlp, NLPBase):
        return _NONE
    cls = type(nlp)
    return Abilities(dense=cls.offers_dense, curvature=cls.offers_curvature, bounds=nlp.bounds,
                     block_size=nlp.block_size, kind=nlp.kind)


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
