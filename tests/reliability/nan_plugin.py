"""An objective plugin that injects NaN / Inf into level 1 for structures that
place a chosen piece: the fault-injection fixture of test_numerical.py."""

from __future__ import annotations

from typing import Any

import numpy as np

from hybrid.objectives.tower import TowerObjective

MODES = ("phi0", "later", "jac", "inf", "reward")


class _Poisoned:
    """Delegates to the real NLP; corrupts evaluate() from evaluation ``after`` on."""

    def __init__(self, inner: Any, mode: str, after: int, owner: Any = None) -> None:
        self.inner, self.mode, self.after, self.calls = inner, mode, after, 0
        self.owner = owner

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def evaluate(self, x):
        phi, J = self.inner.evaluate(x)
        self.calls += 1
        if self.calls > self.after and phi.size:
            if self.owner is not None:
                self.owner.faults += 1
            phi = phi.copy()
            if self.mode == "jac":
                J = J.copy()
                J.data[:] = np.nan
            elif self.mode == "inf":
                phi[-1] = np.inf
            else:
                phi[0] = np.nan
        return phi, J


class NaNObjective(TowerObjective):
    """The tower objective, with a numerical fault whenever ``poison`` is placed."""

    name = "nan-tower"

    def __init__(self, poison: str = "b4", mode: str = "phi0", **options: Any) -> None:
        super().__init__(**options)
        if mode not in MODES:
            raise ValueError(mode)
        self.poison, self.mode = poison, mode
        self.poisoned_builds = 0
        self.faults = 0  # evaluations corrupted

    def _hit(self, structure) -> bool:
        return self.poison in structure.movable

    def build(self, structure, geometry, space=None):
        nlp = super().build(structure, geometry, space)
        if not self._hit(structure) or self.mode == "reward":
            return nlp
        self.poisoned_builds += 1
        return _Poisoned(nlp, self.mode, after=0 if self.mode in ("phi0", "jac", "inf") else 1,
                         owner=self)

    def reward(self, structure, space=None) -> float:
        r = super().reward(structure, space)
        return float("nan") if self.mode == "reward" and self._hit(structure) else r
