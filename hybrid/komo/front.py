"""One front door for every level's NLP: :func:`solve` picks the solver from the problem.

Why (Drake's ``Solve()``, cvxpy's solver choice): callers describe a problem, not
an algorithm, so that a new level or a new objective needs no solver switch of its
own. What an NLP declares (:func:`hybrid.komo.nlp.abilities`) decides:

1. time slices (``block_size``: KOMO's keyframes and paths) -> the augmented
   Lagrangian (:mod:`hybrid.komo.solver`): its Gauss-Newton normal matrix is banded
   in those blocks and factored as such, where the SQP's QPs would be dense or
   generic sparse;
2. constraint curvature (``curvature(x, w)``: level 1's psi) -> the trust-region SQP
   (:mod:`hybrid.komo.sqp`): inequalities active at the optimum, handled by its QPs
   with the Lagrangian's Hessian (measured on random full tower rollouts: 4-5x fewer
   milliseconds than the AL at 20-30 objects, lower f where both are feasible);
3. otherwise by size: up to :data:`SQP_MAX_DIM` variables the SQP (dense QPs of a
   millisecond), above it the AL.

An explicit :class:`Algorithm` in :class:`SolveOptions` overrides the choice (for
comparisons: ``hybrid bench lgp-end --method``). Each solver's module is imported
only when it runs (the AL's import, scipy.linalg and its linear-solver cache, took
~0.13 s, measured as ~0.35 ms per level-1 solve over a few hundred end states).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from hybrid.komo.nlp import NLP, SolveResult, Tolerances, abilities

if TYPE_CHECKING:
    from hybrid.komo.solver import SolverOptions
    from hybrid.komo.sqp import SQPOptions

SQP_MAX_DIM = 200  # the SQP's dense-QP limit (SQPOptions.dense_max_dim): above, generic NLPs go to the AL


class Algorithm(Enum):
    """The solvers behind :func:`solve`."""

    SQP = "sqp"  # hybrid.komo.sqp.solve_sqp
    AL = "al"  # hybrid.komo.solver.solve


@dataclass(frozen=True)
class SolveOptions:
    """Settings per solver (None: that solver's defaults) and an optional explicit choice."""

    sqp: SQPOptions | None = None
    al: SolverOptions | None = None
    algorithm: Algorithm | None = None  # None: chosen from the problem (:func:`choose`)


def choose(nlp: NLP, algorithm: Algorithm | None = None) -> Algorithm:
    """The solver :func:`solve` runs on ``nlp`` (the module docstring's rule), or
    ``algorithm`` when one is given."""
    if algorithm is not None:
        return algorithm
    ab = abilities(nlp)
    if ab.block_size:
        return Algorithm.AL
    if ab.curvature:
        return Algorithm.SQP
    return Algorithm.SQP if nlp.dim <= SQP_MAX_DIM else Algorithm.AL


def solve(nlp: NLP, x0: np.ndarray | None = None, *, tol: Tolerances = Tolerances(),  # noqa: B008
          options: SolveOptions | None = None,
          observer: Callable[[dict], None] | None = None) -> SolveResult:
    """Minimize the SOS rows of ``nlp`` subject to its EQ (=0) and INEQ (<=0) rows with
    the solver :func:`choose` picks. ``observer`` sees the AL's outer iterations (the
    SQP reports its steps in ``history`` only). Never raises for numerical trouble."""
    opt = options or SolveOptions()
    if choose(nlp, opt.algorithm) is Algorithm.SQP:
        from hybrid.komo.sqp import solve_sqp

        return solve_sqp(nlp, x0, tol=tol, options=opt.sqp)
    from hybrid.komo.solver import solve as solve_al

    return solve_al(nlp, x0, tol=tol, options=opt.al, observer=observer)
