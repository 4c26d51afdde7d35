"""Features on the raw configuration vector (no world model needed).

These let the solver machinery and the banded path be tested on their own:
``JointState`` (q itself; with order 1/2 in a term it becomes velocity /
acceleration) and ``JointLimits`` (lo - q <= 0, q - hi <= 0 as INEQ rows).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class JointState:
    """y = x[columns]: the selected coordinates of each configuration."""

    columns: np.ndarray
    dim: int = field(init=False)

    def __post_init__(self) -> None:
        self.columns = np.asarray(self.columns, dtype=np.int64).ravel()
        self.dim = self.columns.size
        self.row_columns = self.columns

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return X[:, self.columns], np.ones((X.shape[0], self.dim))


@dataclass
class JointLimits:
    """[lo - q, q - hi] for q = x[columns]: use as an INEQ term of order 0."""

    columns: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    dim: int = field(init=False)

    def __post_init__(self) -> None:
        self.columns = np.asarray(self.columns, dtype=np.int64).ravel()
        c = self.columns.size
        self.lo = np.broadcast_to(np.asarray(self.lo, float), (c,)).copy()
        self.hi = np.broadcast_to(np.asarray(self.hi, float), (c,)).copy()
        if np.any(self.lo > self.hi):
            raise ValueError("joint limits: lo > hi")
        self.dim = 2 * c
        self.row_columns = np.concatenate([self.columns, self.columns])
        self._J = np.concatenate([-np.ones(c), np.ones(c)])

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = X[:, self.columns]
        y = np.concatenate([self.lo - q, q - self.hi], axis=1)
        return y, np.broadcast_to(self._J, (X.shape[0], self.dim))


@dataclass
class Sines:
    """y = sin(a * x[columns]) + x[columns]^2: a nonlinear test feature (Jacobian checks)."""

    columns: np.ndarray
    a: float = 1.3
    dim: int = field(init=False)

    def __post_init__(self) -> None:
        self.columns = np.asarray(self.columns, dtype=np.int64).ravel()
        self.dim = self.columns.size

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = X[:, self.columns]  # dense (B, d, d) Jacobian on purpose: exercises the dense layout
        d = self.a * np.cos(self.a * q) + 2.0 * q
        J = d[:, :, None] * np.eye(self.dim)[None]
        return np.sin(self.a * q) + q**2, J
