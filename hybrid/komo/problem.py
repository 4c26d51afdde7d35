"""A KOMO problem as pure data, and its adapter to the :class:`~hybrid.komo.nlp.NLP` contract.

Decision variables are x_0..x_{T-1} in R^n; a fixed prefix x_{-k}..x_{-1}
(the start, repeated for zero initial velocity) closes the finite differences.
A :class:`Term` is feature x time slices x type x scale x target x order: its
residual at slice t is ``scale * (D_k y(x_{t-k:t}) - target)`` where
D_0 y = y_t, D_1 y = (y_t - y_{t-1}) / tau, D_2 y = (y_t - 2 y_{t-1} + y_{t-2}) / tau^2.

The problem knows nothing about solvers (cvxpy's Problem/solver split);
:meth:`KOMOProblem.nlp` builds a :class:`KOMONLP` whose ``evaluate`` runs
every feature once per term over all its slices (vectorized over time) and
writes one CSR Jacobian through a cached COO->CSR permutation, so repeated
evaluations do no sorting. A term only touches x_{t-k:t}, so the Jacobian is
banded with half-bandwidth below (k+1) n, the property the solver exploits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from hybrid.komo.nlp import EQ, INEQ, SOS, NLPBase

_FD = {0: (1.0,), 1: (1.0, -1.0), 2: (1.0, -2.0, 1.0)}


@runtime_checkable
class Feature(Protocol):
    """A differentiable map of single configurations, batched over time slices.

    ``evaluate(X, t)`` gets ``X`` (B, n) configurations at time indices ``t`` (B,)
    (negative for prefix slices; features of switching kinematics use ``t`` to
    know which object is held) and returns ``y`` (B, dim) and ``J`` (B, dim, len(columns)),
    the Jacobian with respect to ``X[:, columns]`` only (a declared sparsity, as Drake's
    Bindings declare theirs). Kinematic features may also offer
    ``evaluate_fk(K, X, t)`` taking precomputed FK of their ``chain`` (see
    :meth:`hybrid.komo.kin.KinState.take`), which the adapter prefers.
    A feature whose every row depends on one coordinate (joint state, limits) may
    declare ``row_columns`` (dim,) and return J as (B, dim): a diagonal Jacobian
    stored without its zeros (7x fewer entries for a 7-joint robot).
    """

    dim: int
    columns: np.ndarray

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class Term:
    """One objective or constraint block: ``feature`` at ``times``, finite-differenced to ``order``."""

    feature: Feature
    times: np.ndarray
    type: int = SOS
    order: int = 0
    scale: float | np.ndarray = 1.0  # broadcast to (len(times), dim)
    target: float | np.ndarray = 0.0  # broadcast to (len(times), dim)
    name: str = ""

    def __post_init__(self) -> None:
        self.times = np.atleast_1d(np.asarray(self.times, dtype=np.int64))
        if self.order not in _FD:
            raise ValueError(f"term '{self.name}': order must be 0, 1 or 2, got {self.order}")
        if self.type not in (SOS, EQ, INEQ):
            raise ValueError(f"term '{self.name}': unknown type {self.type}")

    @property
    def rows(self) -> int:
        return self.times.size * self.feature.dim


@dataclass
class KOMOProblem:
    """Pure data: horizon ``T``, configuration size ``n``, fixed prefix, terms, initialization."""

    T: int
    n: int
    prefix: np.ndarray  # (k, n): x_{-k}..x_{-1}
    tau: float = 1.0
    terms: list[Term] = field(default_factory=list)
    x_init: np.ndarray | None = None  # (T, n); default: the last prefix row everywhere
    bounds: tuple[np.ndarray, np.ndarray] | None = None  # per coordinate, (n,) each
    kind: str = ""  # a label of the problem's shape ('keyframes', 'path'), for reports

    def __post_init__(self) -> None:
        self.prefix = np.atleast_2d(np.asarray(self.prefix, dtype=float))
        if self.prefix.shape[1] != self.n:
            raise ValueError(f"prefix has {self.prefix.shape[1]} columns, expected n={self.n}")

    @property
    def k(self) -> int:
        return self.prefix.shape[0]

    def add(
        self,
        feature: Feature,
        times: Sequence[int] | np.ndarray | slice,
        type: int = SOS,
        order: int = 0,
        scale: float | np.ndarray = 1.0,
        target: float | np.ndarray = 0.0,
        name: str = "",
    ) -> Term:
        """Append a term; ``times`` may be a slice of 0..T-1."""
        if isinstance(times, slice):
            times = np.arange(self.T)[times]
        term = Term(feature, np.asarray(times), type, order, scale, target, name)
        if term.times.size and (term.times.min() < 0 or term.times.max() >= self.T):
            raise ValueError(f"term '{name}': times outside 0..{self.T - 1}")
        if order > self.k:
            raise ValueError(f"term '{name}': order {order} needs a prefix of {order} slices, have {self.k}")
        self.terms.append(term)
        return term

    def initial(self) -> np.ndarray:
        if self.x_init is not None:
            return np.asarray(self.x_init, dtype=float).reshape(self.T, self.n).copy()
        return np.repeat(self.prefix[-1:], self.T, axis=0)

    def nlp(self) -> KOMONLP:
        return KOMONLP(self)


def _column_map(f: Feature) -> np.ndarray:
    """(dim, nc) columns of each output row: all of ``columns`` for a dense feature,
    or one column per row for features declaring ``row_columns`` (J is then (B, dim))."""
    rc = getattr(f, "row_columns", None)
    if rc is not None:
        return np.asarray(rc, dtype=np.int64).reshape(-1, 1)
    cols = np.asarray(f.columns, dtype=np.int64)
    return np.broadcast_to(cols, (f.dim, cols.size))


class KOMONLP(NLPBase):
    """The NLP view of a :class:`KOMOProblem` (x flattened row-major: x[t*n + i])."""

    def __init__(self, problem: KOMOProblem):
        self.problem = problem
        self.kind = problem.kind
        self.block_size = problem.n  # every slice's columns: a block of the banded normal matrix
        self._types = np.concatenate(
            [np.full(tm.rows, tm.type, np.int8) for tm in problem.terms] or [np.zeros(0, np.int8)]
        )
        self._row0 = np.cumsum([0] + [tm.rows for tm in problem.terms])
        self._perm: np.ndarray | None = None
        self._indices: np.ndarray | None = None
        self._indptr: np.ndarray | None = None
        # per-term constants, computed once (the adapter snapshots the problem's terms)
        self._plan = [self._term_plan(tm) for tm in problem.terms]
        if problem.bounds is not None:
            lo, hi = (np.broadcast_to(np.asarray(b, float), (problem.n,)) for b in problem.bounds)
            self.bounds = (np.tile(lo, problem.T), np.tile(hi, problem.T))

    @property
    def dim(self) -> int:
        return self.problem.T * self.problem.n

    @property
    def types(self) -> np.ndarray:
        return self._types

    def initial(self) -> np.ndarray:
        return self.problem.initial().ravel()

    def term_slices(self) -> dict[str, slice]:
        """Row range of each (named) term, for reports."""
        return {tm.name or f"term{i}": slice(self._row0[i], self._row0[i + 1])
                for i, tm in enumerate(self.problem.terms)}

    def _term_plan(self, tm: Term) -> tuple:
        f = tm.feature
        d, m = f.dim, tm.times.size
        coef = _FD[tm.order]
        kk = len(coef)
        # every slice this term reads, evaluated once: t - j for j = 0..order
        need = (tm.times[None, :] - np.arange(kk)[:, None]).ravel()  # (kk*m,)
        c = np.asarray(coef)[:, None, None] / self.problem.tau ** tm.order
        scale = np.broadcast_to(np.asarray(tm.scale, float), (m, d))
        target = np.broadcast_to(np.asarray(tm.target, float), (m, d))
        sc = np.ascontiguousarray(c * scale[None])  # (kk, m, d): scale * finite-difference weight
        tsc = np.ascontiguousarray(scale * target)  # (m, d)
        valid = need >= 0  # prefix slices are constants: no columns
        rows = need + self.problem.k
        # a contiguous block of slices is passed as views (basic slicing), not gathered copies
        sel: np.ndarray | slice = rows
        if rows.size and np.array_equal(rows, np.arange(rows[0], rows[0] + rows.size)):
            sel = slice(int(rows[0]), int(rows[0]) + rows.size)
        diag = getattr(f, "row_columns", None) is not None
        return need, sel, sc, tsc, valid, bool(valid.all()), kk, m, d, diag

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        P = self.problem
        n = P.n
        X = np.concatenate([P.prefix, np.asarray(x, dtype=float).reshape(P.T, n)])  # row t+k is x_t
        phis, vals = [], []
        build = self._perm is None
        fk: dict[int, Any] = {}  # forward kinematics (a KinState) once per chain and evaluation
        rows_l, cols_l = [], []
        for i, (tm, plan) in enumerate(zip(P.terms, self._plan)):
            f = tm.feature
            need, sel, sc, tsc, valid, all_valid, kk, m, d, diag = plan
            if hasattr(f, "evaluate_fk"):
                chain = f.chain  # type: ignore[attr-defined]  # features with evaluate_fk carry their chain
                key = id(chain)
                K = fk.get(key)
                if K is None:
                    K = fk[key] = chain.fk(X)
                y, Jf = f.evaluate_fk(K.take(sel), X[sel], need)
            else:
                y, Jf = f.evaluate(X[sel], need)
            if kk == 1:  # order 0: no finite difference
                phis.append((sc[0] * y.reshape(m, d) - tsc).ravel())
                Jv = Jf.reshape(m, d) * sc[0] if diag else Jf.reshape(m, d, -1) * sc[0][:, :, None]
            else:
                phis.append(((sc * y.reshape(kk, m, d)).sum(axis=0) - tsc).ravel())
                Jv = Jf.reshape(kk, m, d) * sc if diag else Jf.reshape(kk, m, d, -1) * sc[..., None]
            vals.append(Jv.ravel() if all_valid else Jv.reshape(kk * m, d, -1)[valid].ravel())
            if build:
                colmap = _column_map(f)  # (d, nc)
                nc = colmap.shape[1]
                r = self._row0[i] + np.arange(m * d).reshape(1, m, d, 1)
                r = np.broadcast_to(r, (kk, m, d, nc)).reshape(kk * m, d, nc)
                cc = need.reshape(kk, m)[:, :, None, None] * n + colmap[None, None, :, :]
                cc = np.broadcast_to(cc, (kk, m, d, nc)).reshape(kk * m, d, nc)
                rows_l.append(r[valid].ravel())
                cols_l.append(cc[valid].ravel())
        phi = np.concatenate(phis) if phis else np.zeros(0)
        data = np.concatenate(vals) if vals else np.zeros(0)
        if build:
            self._build_pattern(np.concatenate(rows_l) if rows_l else np.zeros(0, np.int64),
                                np.concatenate(cols_l) if cols_l else np.zeros(0, np.int64))
        J = sp.csr_matrix((data[self._perm], self._indices, self._indptr), shape=(phi.size, self.dim))
        return phi, J

    def _build_pattern(self, rows: np.ndarray, cols: np.ndarray) -> None:
        perm = np.lexsort((cols, rows))
        self._perm = perm
        self._indices = cols[perm].astype(np.int32)
        counts = np.bincount(rows, minlength=self._types.size)
        self._indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
