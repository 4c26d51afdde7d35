"""A small NLP from plain functions, for tests, examples and ad-hoc level-1 problems."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from hybrid.komo.nlp import NLPBase


@dataclass
class FunctionNLP(NLPBase):
    """``fun(x) -> phi`` and ``jac(x) -> J`` (dense or sparse); ``jac=None`` uses
    central differences (fine for a handful of variables, slow beyond)."""

    fun: Callable[[np.ndarray], np.ndarray]
    row_types: np.ndarray
    x0: np.ndarray
    jac: Callable[[np.ndarray], np.ndarray | sp.spmatrix] | None = None
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    fd_eps: float = 1e-6
    _types: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._types = np.asarray(self.row_types, dtype=np.int8)
        self.x0 = np.asarray(self.x0, dtype=float).ravel()

    @property
    def dim(self) -> int:
        return self.x0.size

    @property
    def types(self) -> np.ndarray:
        return self._types

    def initial(self) -> np.ndarray:
        return self.x0.copy()

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        phi = np.asarray(self.fun(x), dtype=float).ravel()
        if self.jac is not None:
            J = self.jac(x)
        else:
            J = central_differences(self.fun, x, self.fd_eps)
        return phi, sp.csr_matrix(J)


def central_differences(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Dense Jacobian of ``f`` at ``x`` by central differences (reference for tests)."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((np.asarray(f(x + e), float).ravel() - np.asarray(f(x - e), float).ravel()) / (2 * eps))
    return np.stack(cols, axis=1) if cols else np.zeros((np.asarray(f(x)).size, 0))
