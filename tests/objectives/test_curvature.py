"""Constraint curvature for the SQP's Lagrangian Hessian (``PsiNLP.curvature``):
the stability block's disc rows against their finite-difference Hessian, the
support block's rotated rows against the positive part of theirs, PSD and linear
in the multipliers."""

from __future__ import annotations

import numpy as np
import pytest

from hybrid.lgp.level1.blocks import SupportBlock
from hybrid.lgp.level1.stability import DISC, StabilityBlock
from hybrid.lgp.level1.starts import random_start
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


def _plain_support(blk, P, yaw, w):
    """SupportBlock.curvature's formulas written plainly, over every turning pair."""
    uvals, coef = np.zeros(blk.ent_row.size), np.zeros(blk.n_rows)
    wr = np.maximum(w, 0.0).reshape(blk.m, 4)
    p = np.flatnonzero((wr.max(axis=1) > 0.0) & (blk.turns > 0.0))
    i, o = blk.inner[p], blk.outer[p]
    c, s = np.cos(yaw[o]), np.sin(yaw[o])
    d = P[i, :2] - P[o, :2]
    rx, ry = c * d[:, 0] + s * d[:, 1], c * d[:, 1] - s * d[:, 0]
    sg = blk.SGN[None, :]
    alpha = -sg * np.column_stack([rx, rx, ry, ry])
    beta = np.sqrt(2.0) * sg
    lam = 0.5 * (alpha + np.sqrt(alpha * alpha + 4.0 * beta * beta))
    ut, ub = beta, lam - alpha
    nrm = np.sqrt(ut * ut + ub * ub)
    ut, ub = ut / nrm, ub / (nrm * np.sqrt(2.0))
    bx, by = np.column_stack([-s, -s, -c, -c]), np.column_stack([c, c, -s, -s])
    U = np.zeros((p.size, 4, 6))
    U[:, :, 0], U[:, :, 1], U[:, :, 2], U[:, :, 3], U[:, :, 5] = ub * bx, ub * by, -ub * bx, -ub * by, ut
    uvals[(24 * p[:, None] + np.arange(24)).ravel()] = U.ravel()
    coef[(4 * p[:, None] + np.arange(4)).ravel()] = (wr[p] * blk.scale * lam).ravel()
    return uvals, coef


def _plain_stability(blk, P, yaw, w):
    """StabilityBlock.curvature's formulas written plainly, over every round row."""
    from hybrid.lgp.level1.blocks import EPS_LEN

    com = blk.W[blk._gR] @ P[:, :2]
    a = P[blk._aR, :2]
    e = P[blk._bR, :2] - a
    ee = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]
    t = np.clip(np.where(ee > 1e-12, ((com - a) * e).sum(axis=1) / np.maximum(ee, 1e-12), 0.0), 0.0, 1.0)
    v = com - (a + t[:, None] * e)
    dist = np.sqrt((v * v).sum(axis=1) + EPS_LEN)
    rows = blk._rowR
    coef = np.zeros(blk.n_rows)
    coef[rows] = np.maximum(w[rows], 0.0) * blk.scale / dist
    tang, tr = np.zeros((blk.n_rows, 2)), np.zeros(blk.n_rows)
    tang[rows, 0], tang[rows, 1], tr[rows] = -v[:, 1] / dist, v[:, 0] / dist, t
    te = tr[blk.ent_row]
    k = blk._ew - blk._ea * (1.0 - te) - blk._eb * te
    return np.where(blk._eyaw, 0.0, k * tang.ravel()[blk._eflat]), coef


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_curvature_has_the_bits_of_the_plain_formulas(seed):
    """The blocks' curvature (computed on the weighted rows only, constants folded) and
    PsiNLP's assembly (one bincount into fixed slots) give exactly the numbers of the
    plain formulas: the SQP's iterates must not move when this code is tuned."""
    nlp = _nlp()
    rng = np.random.default_rng(seed)
    x = random_start(nlp.space, rng)
    P, yaw = nlp.space.pose_arrays(x)
    ineq = nlp.types == 2
    w = np.where(ineq & (rng.uniform(size=ineq.size) < 0.3), rng.uniform(-0.5, 2.0, ineq.size), 0.0)
    n = nlp.dim
    C = np.zeros((n, n))
    col = nlp.space.col.ravel()
    for blk, plain in ((SupportBlock, _plain_support), (StabilityBlock, _plain_stability)):
        b, lo = _rows(nlp, blk)
        wb = w[lo:lo + b.n_rows]
        uvals, coef = b.curvature(P, yaw, wb)
        ref_u, ref_c = plain(b, P, yaw, wb)
        rows = np.flatnonzero(ref_c > 0.0)
        assert rows.size  # rows with weight on curved constraints: the comparison is not empty
        assert coef.tobytes() == ref_c.tobytes()
        on = np.isin(b.ent_row, rows)  # entries of rows without a term may hold anything
        assert uvals[on].tobytes() == ref_u[on].tobytes()
        # the assembly as a bincount of the chosen rows' entries alone
        pos = np.full(b.n_rows, -1)
        pos[rows] = np.arange(rows.size)
        cols = col[3 * b.ent_obj + b.ent_coord]
        keep = (cols >= 0) & (pos[b.ent_row] >= 0)
        U = np.bincount(pos[b.ent_row[keep]] * n + cols[keep], weights=ref_u[keep],
                        minlength=rows.size * n).reshape(rows.size, n)
        C += U.T @ (ref_c[rows][:, None] * U)
    assert nlp.curvature(x, w).tobytes() == C.tobytes()
