"""psi(x(T)) as an NLP: term blocks over an end space, one sparse Jacobian.

Why this shape: the sparsity pattern of psi's Jacobian depends only on the
structure, so the map from every block's entries to CSR storage (including
entries that hit the same (row, column) and must be summed, and entries on
constants that are dropped) is computed once, on first use (a dense solver
needs only the flat dense slots, a sparse one only the CSR pattern);
``evaluate`` is then a handful of numpy calls per block plus one ``bincount``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from hybrid.komo.nlp import EQ, INEQ, SOS, NLPBase, violations
from hybrid.lgp.level1.blocks import Block
from hybrid.lgp.level1.space import EndSpace


class PsiNLP(NLPBase):
    """The end-state NLP of one structure: an :class:`hybrid.komo.nlp.NLP` that offers
    dense evaluation, constraint curvature and per-block terms."""

    def __init__(self, space: EndSpace, blocks: Sequence[Block], x0: np.ndarray | None = None):
        self.space = space
        self.blocks = [b for b in blocks if b.n_rows > 0]
        self._dim = space.dim
        n_rows = [b.n_rows for b in self.blocks]
        offs = np.cumsum([0] + n_rows).tolist()
        self.row_slices: dict[str, list[tuple[int, int]]] = {}
        for b, lo, hi in zip(self.blocks, offs[:-1], offs[1:]):
            self.row_slices.setdefault(b.name, []).append((lo, hi))
        self.m = offs[-1]
        self._types = np.repeat(np.array([b.row_type for b in self.blocks], np.int8), n_rows)
        self._offs = offs
        self._x0 = space.to_x(space.P0, space.yaw0) if x0 is None else np.asarray(x0, float)
        # phi at the last few points evaluated (bytes of x -> a copy of phi): level 1
        # asks for terms(x) at the solver's answer, which it evaluated a few calls ago
        self._recent: deque[tuple[bytes, np.ndarray]] = deque(maxlen=8)

    # The Jacobian's storage maps, each built on first use: the dense solvers (level 1
    # at <= 200 variables) only read _flat, the sparse ones only the CSR pattern, and
    # building both up front was a third of the NLP's construction.

    @cached_property
    def _keys(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(kept entries, their keys row * dim + col, number of entries): entries on
        constants (no column) are dropped."""
        if not self.blocks:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), 0
        col = self.space.col.ravel()
        rows = np.concatenate([b.ent_row + lo for b, lo in zip(self.blocks, self._offs[:-1])])
        cols = np.concatenate([col[3 * b.ent_obj + b.ent_coord] for b in self.blocks])
        keep = np.flatnonzero(cols >= 0)
        return keep, rows[keep].astype(np.int64) * max(self._dim, 1) + cols[keep], rows.size

    @cached_property
    def _curvature_blocks(self) -> list:
        """(block, first row, end row, entry slots, kept entries) of the blocks with
        ``curvature``: the slot of each entry on a variable in the block's (rows, dim)
        array (row * dim + col), and which entries those are (None: all of them)."""
        col = self.space.col.ravel()
        out = []
        for b, lo in zip(self.blocks, self._offs[:-1]):
            if not b.has_curvature:
                continue
            cols = col[3 * b.ent_obj + b.ent_coord]
            keep = np.flatnonzero(cols >= 0)
            slots = b.ent_row[keep].astype(np.int64) * self._dim + cols[keep]
            out.append((b, lo, lo + b.n_rows, slots, None if keep.size == cols.size else keep))
        return out

    @cached_property
    def _flat(self) -> np.ndarray:
        """Entry -> flat dense slot (row * dim + col; constants: one slot past the end)."""
        keep, key, n_ent = self._keys
        flat = np.full(n_ent, self.m * self._dim, np.int64)
        flat[keep] = key
        return flat

    @cached_property
    def _pattern(self) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
        """(target, nnz, indices, indptr): the unique (row, col) pairs in CSR order,
        target[e] = slot of entry e (entries on constants go to one extra slot that
        is cut off). Entries come mostly in row order already, so a stable (merge)
        sort of the keys is near-linear, where np.unique's quicksort was not."""
        keep, key, n_ent = self._keys
        dim1 = max(self._dim, 1)
        uniq, slot = _unique_inverse(key)
        nnz = uniq.size
        target = np.full(n_ent, nnz, np.int64)
        target[keep] = slot
        indices = (uniq % dim1).astype(np.int32)
        indptr = np.searchsorted(uniq // dim1, np.arange(self.m + 1)).astype(np.int32)
        return target, nnz, indices, indptr

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def types(self) -> np.ndarray:
        return self._types

    def initial(self) -> np.ndarray:
        return self._x0.copy()

    def residuals(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        x = np.asarray(x, float)
        P, yaw = self.space.pose_arrays(x)
        phis, jacs = [], []
        for b in self.blocks:
            p, j = b.evaluate(P, yaw)
            phis.append(p)
            jacs.append(j)
        phi = np.concatenate(phis) if phis else np.zeros(0)
        self._recent.append((x.tobytes(), phi.copy()))
        return phi, jacs

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        phi, jacs = self.residuals(x)
        data = np.concatenate(jacs) if jacs else np.zeros(0)
        target, nnz, _, _ = self._pattern
        vals = np.bincount(target, weights=data, minlength=nnz + 1)[:nnz]
        return phi, self._csr(vals)

    def evaluate_dense(self, x: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and the Jacobian as a dense array: one ``bincount`` over flat
        (row, column) slots, for dense solvers on small NLPs (no CSR built and undone).

        ``out``: an (m, dim) array that is zero outside the Jacobian's pattern (zeros
        at first, then only ever written by this method of this NLP): only the
        pattern's slots are written, with the same sums. Why: a fresh dense Jacobian
        per call (1.6 MB at 60 objects) cost more in page faults and zeroing than the
        evaluation itself inside the SQP's loop (0.88 against 0.28 ms measured)."""
        phi, jacs = self.residuals(x)
        data = np.concatenate(jacs) if jacs else np.zeros(0)
        if out is None:
            J = np.bincount(self._flat, weights=data, minlength=self.m * self._dim + 1)
            return phi, J[: self.m * self._dim].reshape(self.m, self._dim)
        slots, inverse = self._dense_slots
        vals = np.bincount(inverse, weights=data, minlength=slots.size + 1)
        out.reshape(-1)[slots] = vals[: slots.size]
        return phi, out

    @cached_property
    def _dense_slots(self) -> tuple[np.ndarray, np.ndarray]:
        """(the pattern's distinct flat slots, entry -> index among them; entries on
        constants -> one past the end): the same per-slot sums as the bincount over
        flat slots (a bin adds its entries in entry order either way)."""
        end = self.m * self._dim
        uniq, inverse = _unique_inverse(self._flat)
        slots = uniq[uniq < end]
        inverse = np.where(uniq[inverse] < end, inverse, slots.size)
        return slots, inverse

    def curvature(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """A PSD approximation of ``sum_i w_i Hess(phi_i)`` (dense, n x n) for
        multipliers ``w >= 0`` (one per row), from the blocks that provide one
        (``block.curvature(P, yaw, w_block) -> (u per entry, c per row)``, meaning
        ``sum_r c_r u_r u_r^T``): the constraints' part of the SQP's Lagrangian
        Hessian (see :mod:`hybrid.komo.sqp`).

        ``U`` (a row u_r per row with c_r > 0) is read out of one ``bincount`` of all
        the block's entries into fixed slots (built once, :attr:`_curvature_blocks`):
        a slot's sum is over the same entries in the same order as a ``bincount`` of
        the chosen rows' entries alone, so the numbers are those of that formula, with
        no per-call masks and renumbering (measured ~20 us less per call at 30
        objects, of ~135)."""
        n = self._dim
        C = np.zeros((n, n))
        P = yaw = None
        for b, lo, hi, slots, keep in self._curvature_blocks:
            wb = w[lo:hi]
            if not (wb > 0.0).any():
                continue
            if P is None:
                P, yaw = self.space.pose_arrays(np.asarray(x, float))
            uvals, coef = b.curvature(P, yaw, wb)
            rows = (coef > 0.0).nonzero()[0]
            if not rows.size:
                continue
            U = np.bincount(slots, weights=uvals if keep is None else uvals[keep],
                            minlength=b.n_rows * n).reshape(b.n_rows, n)[rows]
            C += U.T @ (coef[rows][:, None] * U)
        return C

    def _csr(self, vals: np.ndarray) -> sp.csr_matrix:
        """CSR with our fixed, canonical pattern. scipy's constructor re-validates
        the pattern every call (~10-40 us, as much as a term block); when the
        one-time check in :func:`_fast_csr_works` passes we set the arrays directly."""
        if _FAST_CSR:
            J = sp.csr_matrix.__new__(sp.csr_matrix)
            J.data, J.indices, J.indptr = vals, self._pattern[2], self._pattern[3]
            J._shape = (self.m, self._dim)
            J.maxprint = 50
            J.has_sorted_indices = True
            J._has_canonical_format = True
            return J
        return sp.csr_matrix((vals, self._pattern[2], self._pattern[3]), shape=(self.m, self._dim))

    def terms(self, x: np.ndarray) -> dict[str, float]:
        """Per block name: its sos cost, or its max constraint violation (phi taken
        from the recent evaluations when ``x`` is one of them: the same numbers)."""
        xb = np.asarray(x, float).tobytes()
        phi = next((p for key, p in reversed(self._recent) if key == xb), None)
        if phi is None:
            phi, _ = self.residuals(x)
        out: dict[str, float] = {}
        for name, slices in self.row_slices.items():
            seg = np.concatenate([phi[lo:hi] for lo, hi in slices])
            t = self._types[slices[0][0]]
            if t == SOS:
                out[name] = float(seg @ seg)
            elif t == EQ:
                out[name + "_max_eq"] = float(np.abs(seg).max())
            elif t == INEQ:
                out[name + "_max_ineq"] = float(max(0.0, seg.max()))
        out["f"] = violations(phi, self._types)[0]
        return out


def _unique_inverse(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(key, return_inverse=True)`` for keys that come mostly in ascending
    order (entries by row): a stable (merge) sort is near-linear on them, where
    np.unique's quicksort was not (~90 of the ~120 us the dense slots took at 30
    objects)."""
    order = np.argsort(key, kind="stable")
    skey = key[order]
    first = np.empty(skey.size, bool)
    first[:1] = True
    np.not_equal(skey[1:], skey[:-1], out=first[1:])
    inverse = np.empty(skey.size, np.int64)
    inverse[order] = np.cumsum(first, dtype=np.int64) - 1
    return skey[first], inverse


def _fast_csr_works() -> bool:
    """Whether building a csr_matrix by setting its arrays gives the same object
    behaviour as the constructor in the installed scipy (checked once)."""
    try:
        data = np.array([1.0, 2.0, 3.0])
        ind = np.array([0, 2, 1], np.int32)
        ptr = np.array([0, 2, 3], np.int32)
        J = sp.csr_matrix.__new__(sp.csr_matrix)
        J.data, J.indices, J.indptr = data, ind, ptr
        J._shape = (2, 3)
        J.maxprint = 50
        J.has_sorted_indices = True
        J._has_canonical_format = True
        ref = sp.csr_matrix((data, ind, ptr), shape=(2, 3))
        v = np.array([1.0, -1.0, 0.5])
        ok = (J.shape == ref.shape and np.array_equal(J.toarray(), ref.toarray())
              and np.allclose(J @ v, ref @ v) and np.allclose(J.T @ np.ones(2), ref.T @ np.ones(2))
              and np.array_equal((J.T @ J).toarray(), (ref.T @ ref).toarray())
              and np.array_equal(J.copy().toarray(), ref.toarray()) and J.nnz == 3)
        return bool(ok)
    except Exception:  # noqa: BLE001 - any change in scipy's internals: use the constructor
        return False


_FAST_CSR = _fast_csr_works()
