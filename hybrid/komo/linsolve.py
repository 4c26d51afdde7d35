"""Symmetric positive-definite solves for the Gauss-Newton step, chosen by structure.

The normal matrix ``H = Jw^T Jw + damping I`` of a KOMO path problem is
block-banded (a term couples at most k+1 consecutive time slices), so its
Cholesky factor costs O(n u^2) in banded storage instead of O(n^3) dense; that
is the whole reason KOMO scales to 1000 steps. Small problems (level 1 end
states, keyframes) are cheaper dense, and a problem whose band is too wide for
banded storage goes to a sparse LU. The choice is made once per pattern
(:class:`StructureCache`) from the Jacobian's sparsity, so repeated
iterations pay only the numeric work.

BLAS is limited to one thread for every factorization: measured here,
``cholesky_banded`` at n=15000, u=44 takes 6 ms on one thread and anywhere from
28 ms to 11 s with two (the threads fight over two shared cores).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla


@lru_cache(maxsize=1)
def _blas_controller():  # created lazily once scipy's BLAS is loaded; immutable afterwards
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def half_bandwidth(J: sp.csr_matrix) -> int:
    """Half-bandwidth of J^T J: the widest column span of any row of J."""
    indptr = J.indptr
    nnz_rows = np.flatnonzero(np.diff(indptr))
    if nnz_rows.size == 0:
        return 0
    starts = indptr[nnz_rows]
    cmax = np.maximum.reduceat(J.indices, starts)
    cmin = np.minimum.reduceat(J.indices, starts)
    return int((cmax - cmin).max())


@dataclass
class StructureCache:
    """Which linear solver a Jacobian pattern gets, remembered across iterations.

    Keyed on (shape, nnz): KOMO adapters return the same pattern at every
    iteration, so the bandwidth scan runs once per solve.
    """

    dense_max_dim: int = 300
    force: str | None = None  # 'dense' | 'banded' | 'sparse' overrides the choice (tests, benchmarks)
    key: tuple | None = None
    method: str = "dense"
    bandwidth: int = 0

    def choose(self, J: sp.csr_matrix) -> str:
        key = (J.shape, J.nnz)
        if key != self.key:
            self.key = key
            n = J.shape[1]
            if self.force is not None:
                self.method, self.bandwidth = self.force, half_bandwidth(J)
            elif n <= 64:
                self.method, self.bandwidth = "dense", n - 1
            else:
                u = half_bandwidth(J)
                self.bandwidth = u
                # banded storage is (u+1) x n: worthwhile while the band is a small part of n
                if (u + 1) * 4 <= n:
                    self.method = "banded"
                else:
                    self.method = "dense" if n <= self.dense_max_dim else "sparse"
        return self.method


def normal_matrix_dense(Jw: sp.csr_matrix) -> np.ndarray:
    """J^T J as a dense array, from the sparse product (J is sparse even when small:
    a dense A^T A was 2 ms for a 784 x 208 keyframe Jacobian)."""
    return (Jw.T.tocsr() @ Jw).toarray()


def normal_matrix_banded(Jw: sp.csr_matrix, u: int) -> np.ndarray:
    """J^T J written straight into LAPACK upper banded storage ab[u + i - j, j].

    scipy's sparse product then one scatter: measured 3.9 ms for a 25-object
    path (37600 x 13000, u = 26), faster than a pattern-cached bincount (5.7 ms)."""
    n = Jw.shape[1]
    H = (Jw.T.tocsr() @ Jw).tocoo()
    keep = H.row <= H.col
    r, c, v = H.row[keep], H.col[keep], H.data[keep]
    if c.size:  # a pattern that changed under the cache: widen rather than wrap indices
        u = max(u, int((c - r).max()))
    ab = np.zeros((u + 1, n))
    ab[u + r - c, c] = v  # a sparse product's COO has no duplicate entries
    return ab


class SolveFailed(Exception):
    """The damped normal matrix was not positive definite at this damping."""


def solve_spd(method: str, Jw: sp.csr_matrix, g: np.ndarray, damping: float, u: int,
              limit_threads: bool = True) -> np.ndarray:
    """Solve (Jw^T Jw + damping I) dx = g by the chosen method (``limit_threads=False``
    when the caller already holds the one-thread BLAS limit)."""
    n = Jw.shape[1]
    if not limit_threads:
        return _solve(method, Jw, g, damping, u, n)
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _solve(method, Jw, g, damping, u, n)


def solve_dense(Jw: np.ndarray, g: np.ndarray, damping: float) -> np.ndarray:
    """The same system for a dense (small) Jacobian."""
    H = Jw.T @ Jw
    H[np.diag_indices(H.shape[0])] += damping
    try:
        c = sla.cho_factor(H, lower=False, check_finite=False)
    except np.linalg.LinAlgError as e:
        raise SolveFailed(str(e)) from e
    return sla.cho_solve(c, g, check_finite=False)


def _solve(method: str, Jw: sp.csr_matrix, g: np.ndarray, damping: float, u: int, n: int) -> np.ndarray:
    if method == "dense":
        H = normal_matrix_dense(Jw)
        H[np.diag_indices(n)] += damping
        try:
            c = sla.cho_factor(H, lower=False, check_finite=False)
        except np.linalg.LinAlgError as e:
            raise SolveFailed(str(e)) from e
        return sla.cho_solve(c, g, check_finite=False)
    if method == "banded":
        ab = normal_matrix_banded(Jw, u)
        ab[-1] += damping  # the diagonal (upper storage)
        try:
            cb = sla.cholesky_banded(ab, lower=False, check_finite=False)
        except np.linalg.LinAlgError as e:
            raise SolveFailed(str(e)) from e
        return sla.cho_solve_banded((cb, False), g, check_finite=False)
    H = (Jw.T.tocsr() @ Jw + damping * sp.eye(n, format="csr")).tocsc()
    try:
        lu = spla.splu(H, permc_spec="MMD_AT_PLUS_A")
    except RuntimeError as e:
        raise SolveFailed(str(e)) from e
    x = lu.solve(g)
    if not np.all(np.isfinite(x)):
        raise SolveFailed("non-finite sparse solve")
    return x
