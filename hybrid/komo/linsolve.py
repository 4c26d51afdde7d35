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
    gram_max_pairs: int = 200_000  # pattern-cached J^T J (BandedGram) up to this many entry pairs
    gram: BandedGram | None = None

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

    def banded_gram(self, J: sp.csr_matrix, block: int | None = None) -> BandedGram | None:
        """The pattern-cached J^T J for a small banded J (None: use the sparse product);
        ``block``: the size of the diagonal blocks to batch (a KOMO slice)."""
        if self.method != "banded":
            return None
        if self.gram is not None and self.gram.matches(J):
            return self.gram
        if BandedGram.pairs_count(J.indptr) > self.gram_max_pairs:
            return None
        self.gram = BandedGram(J.indptr, J.indices, J.shape[1], self.bandwidth, block)
        return self.gram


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


class BandedGram:
    """J^T J in upper banded storage for one fixed CSR pattern, from precomputed
    index maps: no sparse-matrix arithmetic per iteration.

    Why: for small banded problems (keyframes: 2450 x 650) scipy's sparse product
    spends most of its time in conversions (transpose, maxnnz pass, COO, masks);
    with the pattern fixed across iterations every product's target cell is known
    in advance. With ``block`` (the slice size n of a KOMO problem) the rows whose
    entries all lie in one slice -- most of them: poses, collisions -- are packed
    into a dense (blocks, rows, block) tensor and multiplied as a batch of small
    dense Gram matrices; the remaining rows (finite differences across slices,
    one-entry rows) go through a gather-multiply-bincount over their entry pairs.
    Large paths keep the sparse product (measured there: faster than a
    pattern-cached bincount, 3.9 vs 5.7 ms)."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, n: int, u: int, block: int | None = None):
        self.indptr, self.indices = indptr.copy(), indices.copy()
        lens = np.diff(indptr).astype(np.int64)
        nrows = lens.size
        erow = np.repeat(np.arange(nrows), lens)  # the row of every stored entry
        cols = indices.astype(np.int64)
        self.n = n
        blocked = np.zeros(nrows, bool)
        if block is not None and block > 1 and cols.size:
            bs = int(block)
            first = np.minimum.reduceat(cols, indptr[:-1][lens > 0]) // bs
            last = np.maximum.reduceat(cols, indptr[:-1][lens > 0]) // bs
            nz = np.flatnonzero(lens > 0)
            blocked[nz[(first == last) & (lens[nz] >= 2)]] = True
        # -- dense blocks: row r of block k goes to slot s(r) of tensor[k]
        u_blk = 0
        self.bpos = None
        if blocked.any():
            assert block is not None  # rows are blocked only with a block size
            bs = int(block)
            rows_b = np.flatnonzero(blocked)
            k_of_row = np.full(nrows, -1, np.int64)
            k_of_row[rows_b] = cols[indptr[rows_b]] // bs
            order = np.argsort(k_of_row[rows_b], kind="stable")
            rb = rows_b[order]
            kb = k_of_row[rb]
            slot = np.arange(rb.size) - np.searchsorted(kb, kb, side="left")
            slot_of_row = np.full(nrows, -1, np.int64)
            slot_of_row[rb] = slot
            nb = -(-n // bs)
            R = int(slot.max()) + 1
            ent = np.flatnonzero(blocked[erow])
            er = erow[ent]
            self.bent = ent  # entries packed into the tensor
            self.brow = er
            self.bpos = ((k_of_row[er] * R + slot_of_row[er]) * bs + (cols[ent] - k_of_row[er] * bs))
            self.bshape = (nb, R, bs)
            ta, tb = np.triu_indices(bs)
            kk = np.repeat(np.arange(nb), ta.size)
            ra, cb = kk * bs + np.tile(ta, nb), kk * bs + np.tile(tb, nb)
            ok = cb < n
            u_blk = bs - 1 if ok.any() else 0
            self._blk_src = (kk * bs * bs + np.tile(ta * bs + tb, nb))[ok]
            self._blk_ra, self._blk_cb = ra[ok], cb[ok]
        # -- the other rows: every entry pair (a <= b by position) of each row
        lens_g = np.where(blocked, 0, lens)
        ia_l, ib_l = [], []
        for L in np.unique(lens_g[lens_g > 0]):
            starts = indptr[:-1][lens_g == L]
            ti, tj = np.triu_indices(int(L))
            ia_l.append((starts[:, None] + ti[None]).ravel())
            ib_l.append((starts[:, None] + tj[None]).ravel())
        ia = np.concatenate(ia_l) if ia_l else np.zeros(0, np.int64)
        ib = np.concatenate(ib_l) if ib_l else np.zeros(0, np.int64)
        ca, cb = cols[ia], cols[ib]
        r, c = np.minimum(ca, cb), np.maximum(ca, cb)
        self.u = max(u, u_blk, int((c - r).max()) if c.size else 0)
        self.ia, self.ib = ia, ib
        self.prow = erow[ia]  # the row each product comes from
        self.target = (self.u + r - c) * n + c
        # two different entries of one row in the same column meet twice in J^T J
        dup = (ia != ib) & (ca == cb)
        self.w = np.where(dup, 2.0, 1.0) if dup.any() else None
        if self.bpos is not None:
            self.blk_target = (self.u + self._blk_ra - self._blk_cb) * n + self._blk_cb

    @staticmethod
    def pairs_count(indptr: np.ndarray) -> int:
        lens = np.diff(indptr).astype(np.int64)
        return int((lens * (lens + 1) // 2).sum())

    def matches(self, J: sp.csr_matrix) -> bool:
        return (J.indptr.shape == self.indptr.shape and J.indices.shape == self.indices.shape
                and np.array_equal(J.indptr, self.indptr) and np.array_equal(J.indices, self.indices))

    def __call__(self, data: np.ndarray) -> np.ndarray:
        return self.weighted(self.products(data), None)

    def products(self, data: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """What :meth:`weighted` needs of J's data: pair products and packed block entries."""
        v = data[self.ia] * data[self.ib]
        if self.w is not None:
            v *= self.w
        return v, (data[self.bent] if self.bpos is not None else None)

    def weighted(self, prods: tuple[np.ndarray, np.ndarray | None], w: np.ndarray | None) -> np.ndarray:
        """(diag(w) J)^T (diag(w) J) in banded storage from :meth:`products` (w per row of J)."""
        v, bvals = prods
        if w is not None:
            v = v * (w * w)[self.prow]
        ab = np.bincount(self.target, v, minlength=(self.u + 1) * self.n)
        if bvals is not None:
            T = np.zeros(self.bshape)
            T.reshape(-1)[self.bpos] = bvals if w is None else bvals * w[self.brow]
            H = np.matmul(T.transpose(0, 2, 1), T)  # (blocks, bs, bs)
            ab[self.blk_target] += H.reshape(-1)[self._blk_src]
        return ab.reshape(self.u + 1, self.n)


class SolveFailed(Exception):
    """The damped normal matrix was not positive definite at this damping."""


def solve_spd(method: str, Jw: sp.csr_matrix, g: np.ndarray, damping: float, u: int,
              limit_threads: bool = True, gram: BandedGram | None = None) -> np.ndarray:
    """Solve (Jw^T Jw + damping I) dx = g by the chosen method (``limit_threads=False``
    when the caller already holds the one-thread BLAS limit; ``gram``: a
    :class:`BandedGram` of Jw's pattern for the banded method)."""
    n = Jw.shape[1]
    if not limit_threads:
        return _solve(method, Jw, g, damping, u, n, gram)
    with _blas_controller().limit(limits=1, user_api="blas"):
        return _solve(method, Jw, g, damping, u, n, gram)


def solve_banded_normal(ab: np.ndarray, g: np.ndarray, damping: float) -> np.ndarray:
    """Solve (H + damping I) dx = g for H in upper banded storage (overwritten)."""
    ab[-1] += damping
    # LAPACK directly: scipy's cholesky_banded / cho_solve_banded wrappers cost more
    # than the factorization itself at keyframe sizes (650 x 14)
    cb, info = sla.lapack.dpbtrf(ab, lower=0, overwrite_ab=1)
    if info != 0:
        raise SolveFailed(f"dpbtrf info {info}")
    x, info = sla.lapack.dpbtrs(cb, g, lower=0)
    if info != 0:
        raise SolveFailed(f"dpbtrs info {info}")
    return x


def solve_dense(Jw: np.ndarray, g: np.ndarray, damping: float) -> np.ndarray:
    """The same system for a dense (small) Jacobian."""
    H = Jw.T @ Jw
    H[np.diag_indices(H.shape[0])] += damping
    try:
        c = sla.cho_factor(H, lower=False, check_finite=False)
    except np.linalg.LinAlgError as e:
        raise SolveFailed(str(e)) from e
    return sla.cho_solve(c, g, check_finite=False)


def _solve(method: str, Jw: sp.csr_matrix, g: np.ndarray, damping: float, u: int, n: int,
           gram: BandedGram | None = None) -> np.ndarray:
    if method == "dense":
        H = normal_matrix_dense(Jw)
        H[np.diag_indices(n)] += damping
        try:
            c = sla.cho_factor(H, lower=False, check_finite=False)
        except np.linalg.LinAlgError as e:
            raise SolveFailed(str(e)) from e
        return sla.cho_solve(c, g, check_finite=False)
    if method == "banded":
        ab = gram(Jw.data) if gram is not None else normal_matrix_banded(Jw, u)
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
