"""Constraint curvature for the SQP's Lagrangian Hessian (``PsiNLP.curvature``):
the stability block's disc rows against their finite-difference Hessian, the
support block's rotated rows against the positive part of theirs, PSD and linear
in the multipliers."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid.lgp.endstate import random_start
from hybrid.objectives.stability import DISC, StabilityBlock
from hybrid.objectives.terms import SupportBlock
from hybrid.objectives.tower import TowerObjective

from .helpers import structure
from .test_stability import TALL, _geo


def _nlp():
    return TowerObjective().build(structure(TALL), _geo())


def _row_hessian(nlp, x, row, eps=1e-5):
    """Central differences of the analytic Jacobian row, symmetrized."""
    n = nlp.dim
    H = np.zeros((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = eps
        H[:, k] = (nlp.evaluate(x + e)[1].toarray()[row] - nlp.evaluate(x - e)[1].toarray()[row]) / (2 * eps)
    return 0.5 * (H + H.T)


def _unit(nlp, row):
    w = np.zeros(len(nlp.types))
    w[row] = 1.0
    return w


def _rows(nlp, cls):
    blk = next(b for b in nlp.blocks if isinstance(b, cls))
    (lo, _), = nlp.row_slices[blk.name]
    return blk, lo


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_disc_rows_curvature_is_their_hessian(seed):
    nlp = _nlp()
    x = random_start(nlp.space, np.random.default_rng(seed))
    blk, lo = _rows(nlp, StabilityBlock)
    discs = np.flatnonzero(blk.kind[blk.row_group] == DISC)
    curved = 0
    for r in discs:  # (a post alone on the table is its own region: a constant row)
        H = _row_hessian(nlp, x, lo + r)
        curved += np.abs(H).max() > 1.0
        np.testing.assert_allclose(nlp.curvature(x, _unit(nlp, lo + r)), H, atol=2e-3 * max(np.abs(H).max(), 1.0))
    assert curved >= 2  # curved rows were compared: the test can fail


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rotated_support_rows_curvature_is_the_positive_part_of_their_hessian(seed):
    nlp = _nlp()
    x = random_start(nlp.space, np.random.default_rng(seed))
    blk, lo = _rows(nlp, SupportBlock)
    turning = np.flatnonzero(np.repeat(blk.turns, 4) > 0)
    fixed_outer = np.flatnonzero(np.repeat(nlp.space.col[blk.outer, 2], 4) < 0)
    assert turning.size and fixed_outer.size
    for r in turning:
        H = _row_hessian(nlp, x, lo + r)
        ev, V = np.linalg.eigh(H)
        positive = (V * np.maximum(ev, 0.0)) @ V.T
        assert ev.min() < -1e-3 and ev.max() > 1e-3  # indefinite: only its positive part
        np.testing.assert_allclose(nlp.curvature(x, _unit(nlp, lo + r)), positive, atol=1e-6 * 10)
    for r in fixed_outer[:4]:  # the table does not turn: these rows are linear
        np.testing.assert_allclose(_row_hessian(nlp, x, lo + r), 0.0, atol=1e-6)
        assert not nlp.curvature(x, _unit(nlp, lo + r)).any()


def test_curvature_is_psd_and_linear_in_the_multipliers():
    nlp = _nlp()
    rng = np.random.default_rng(7)
    x = random_start(nlp.space, rng)
    ineq = nlp.types == 2
    w1, w2 = np.where(ineq, rng.uniform(0, 1, ineq.size), 0.0), np.where(ineq, rng.uniform(0, 1, ineq.size), 0.0)
    C1, C2 = nlp.curvature(x, w1), nlp.curvature(x, w2)
    np.testing.assert_allclose(nlp.curvature(x, w1 + 2.0 * w2), C1 + 2.0 * C2, atol=1e-9)
    assert np.linalg.eigvalsh(C1).min() > -1e-9 and np.abs(C1).max() > 0.0
    assert not nlp.curvature(x, np.zeros(ineq.size)).any()
