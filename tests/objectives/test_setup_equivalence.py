"""The vectorized level-1 setup builds exactly the arrays of the straightforward
per-object / per-row formulas (tests/objectives/reference_setup.py), on random
generated structures, and psi's Jacobian on those structures matches central
differences."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hybrid.lgp.level1.blocks import OffsetBlock, SpreadBlock
from hybrid.lgp.level1.geometry import Body
from hybrid.lgp.level1.space import build_space
from hybrid.lgp.level1.stability import StabilityBlock, _group_sums, exclusive_membership
from hybrid.lgp.level1.stable import StructureParams, stable_structure_blocks
from hybrid.objectives.tower import TowerObjective

from . import reference_setup as ref
from .helpers import fd_jacobian, side_position, structure, table


def random_tower(rng: np.random.Generator, n: int, held: bool = False):
    """(structure, geometry) of n random pieces: each on the table, on one earlier
    piece, or (boards) on two or three earlier pieces; random sizes and yaws;
    optionally one piece held and some never placed."""
    bodies = [table()]
    supports: dict[str, tuple[str, ...]] = {}
    placed: list[str] = []
    for i in range(n):
        is_box = rng.random() < 0.5
        name = f"{'b' if is_box else 'c'}{i}"
        pos = side_position(i)
        if is_box:
            b = Body.box(name, rng.uniform(0.1, 0.5), rng.uniform(0.1, 0.6), rng.uniform(0.01, 0.05),
                         pos, yaw=float(rng.uniform(-1, 1)))
        else:
            b = Body.cylinder(name, rng.uniform(0.02, 0.08), rng.uniform(0.05, 0.3), pos)
        bodies.append(b)
        u = rng.random()
        if u < 0.1:
            continue  # never placed
        if not placed or u < 0.3:
            supports[name] = ("target",)
        elif is_box and len(placed) >= 2 and u < 0.6:
            k = 3 if (len(placed) >= 3 and u < 0.35) else 2
            supports[name] = tuple(sorted(rng.choice(placed, k, replace=False).tolist()))
        else:
            supports[name] = (str(rng.choice(placed)),)
        placed.append(name)
    geo = {b.name: b for b in bodies}
    h = None
    if held and placed:
        # the held piece must carry nothing
        tops = [p for p in placed if not any(p in ss for ss in supports.values())]
        h = tops[-1]
        supports.pop(h)
    ks = structure(supports, held=h, movable=set(supports) | ({h} if h else set()),
                   extra=tuple(b.name for b in bodies))
    return ks, geo


CASES = [(seed, n) for seed in range(6) for n in (1, 3, 8, 20, 45)]


def _shuffled_space(rng, n):
    """A space-like object whose index order is NOT supporters-first."""
    names = [f"o{i}" for i in range(n)]
    supports = {}
    for i in range(1, n):
        k = int(rng.integers(0, 4))
        if k:
            supports[names[i]] = tuple(sorted(rng.choice(names[:i], min(k, i), replace=False).tolist()))
    perm = rng.permutation(n)
    index = {x: int(perm[i]) for i, x in enumerate(names)}
    return SimpleNamespace(n=n, index=index, supports=supports)


@pytest.mark.parametrize("seed", range(8))
def test_exclusive_membership_matches_the_fixpoint(seed):
    rng = np.random.default_rng(seed)
    for n in (1, 2, 7, 30, 70):
        sp = _shuffled_space(rng, n) if seed % 2 else build_space(*random_tower(rng, n))
        sups = [()] * sp.n
        for x, ss in sp.supports.items():
            sups[sp.index[x]] = tuple(sp.index[s] for s in ss)
        if not seed % 2:
            assert tuple(sups) == sp.sup_index
        M = exclusive_membership(sups)
        assert M.shape == (sp.n, sp.n)
        for y in range(sp.n):
            assert np.flatnonzero(M[y]).tolist() == ref.exclusive_subtree(sp, y)


def test_group_sums_are_numpys_sums_bit_for_bit():
    rng = np.random.default_rng(0)
    for L in (1, 5, 7, 8, 9, 15, 16, 17, 64, 127, 128, 129, 200):
        n = rng.integers(1, L + 1, 40)
        n[0] = L
        vol = rng.random(L) * 10.0 ** rng.uniform(-4, 4, L)
        M = np.zeros((40, L), bool)
        for g in range(40):
            M[g, rng.choice(L, n[g], replace=False)] = True
        got = _group_sums(vol, M)
        want = np.array([vol[np.flatnonzero(M[g])].sum() for g in range(40)])
        assert np.array_equal(got, want), L


@pytest.mark.parametrize("seed,n", CASES)
def test_stability_block_equals_the_reference(seed, n):
    sp = build_space(*random_tower(np.random.default_rng(seed), n, held=seed % 3 == 0))
    blk = StabilityBlock(sp)
    want = ref.stability_arrays(sp)
    for k, v in want.items():
        got = getattr(blk, k)
        assert got.shape == v.shape and np.array_equal(got, v), k  # bit for bit


@pytest.mark.parametrize("seed,n", CASES)
def test_spread_and_offset_blocks_equal_the_reference(seed, n):
    sp = build_space(*random_tower(np.random.default_rng(seed), n))
    for p in (StructureParams(), StructureParams(align_single_all=True)):
        sg, sw, an, og, ow = ref.tower_groups(sp, p)
        blocks = {b.name: b for b in stable_structure_blocks(sp, p)}
        if sg:
            s = blocks["spread"]
            er, ek, ec = ref.spread_entries(sg)
            assert np.array_equal(s.members, np.concatenate(sg))
            assert np.array_equal(s.ent_row, er) and np.array_equal(s.e_k, ek) and np.array_equal(s.ent_coord, ec)
            assert np.array_equal(s.w, np.repeat(sw, [len(g) for g in sg]))
            s2 = SpreadBlock([np.array(g) for g in sg], np.array(sw), sp)  # arrays work as groups too
            assert np.array_equal(s2.ent_obj, s.ent_obj)
        else:
            assert "spread" not in blocks
        if an:
            o = blocks["center"]
            want = ref.offset_arrays(an, og, ow, sp.n)
            assert np.array_equal(o.anchors, an) and np.array_equal(o.A, want["A"])
            for k in ("ent_row", "ent_obj", "ent_coord"):
                assert np.array_equal(getattr(o, k), want[k]), k
            assert np.array_equal(o.vals, want["vals"])
            o2 = OffsetBlock(np.array(an), [np.array(g) for g in og], np.array(ow), sp)
            assert np.array_equal(o2.vals, o.vals)
        else:
            assert "center" not in blocks


@pytest.mark.parametrize("seed", range(4))
def test_random_structures_jacobian_matches_central_differences(seed):
    rng = np.random.default_rng(100 + seed)
    ks, geo = random_tower(rng, 12, held=seed == 1)
    nlp = TowerObjective().build(ks, geo)
    assert nlp.dim > 0
    for _ in range(3):
        x = nlp.initial() + rng.normal(0.0, 0.05, nlp.dim)
        phi, J = nlp.evaluate(x)
        phid, Jd = nlp.evaluate_dense(x)
        assert np.array_equal(phi, phid) and np.array_equal(J.toarray(), Jd)
        np.testing.assert_allclose(Jd, fd_jacobian(nlp, x), atol=2e-5, rtol=1e-4)


@pytest.mark.parametrize("seed", range(6))
def test_untangle_equals_the_pair_by_pair_walk(seed):
    """Starts with many coincident objects (pushes that cascade into later pairs)."""
    from hybrid.lgp.level1.blocks import SeparationBlock

    rng = np.random.default_rng(seed)
    sp = build_space(*random_tower(rng, 30))
    blk = next(b for b in stable_structure_blocks(sp, StructureParams()) if isinstance(b, SeparationBlock))
    movable = sp.col[:, 0] >= 0
    for spread in (0.0, 0.003, 0.05):
        P = sp.P0.copy()
        P[:, :2] = rng.choice(3, (sp.n, 1)) * 0.004 + rng.uniform(-spread, spread, (sp.n, 2))
        want = ref.untangle(blk, P, movable)
        assert np.array_equal(blk.untangle(P, movable), want)
        if spread == 0.0:
            assert not np.array_equal(want, P)  # the case does push things


@pytest.mark.parametrize("seed,n", CASES)
def test_space_pairs_pattern_and_start_equal_the_reference(seed, n):
    from hybrid.lgp.level1 import stable
    from hybrid.lgp.level1.starts import naive_start
    from hybrid.objectives import tower as tw

    ks, geo = random_tower(np.random.default_rng(seed), n, held=seed % 3 == 1)
    sp = build_space(ks, geo)
    want = ref.build_space_fields(ks, geo)
    assert sp.names == want["names"] and sp.dim == want["dim"] and sp.supports == want["supports"]
    assert np.array_equal(sp.col, want["col"]) and np.array_equal(sp.P0, want["P0"])
    assert sp.mismatch == want["mismatch"] and sp.depth == want["depth"]
    assert tw.tower_reward(ks, sp) == tw.tower_reward(ks)
    for f in ("support_pairs", "sharing_pairs", "level_pairs"):
        got, exp = getattr(stable, f)(sp), getattr(ref, f)(sp)
        assert all(np.array_equal(g, e) and g.dtype == e.dtype for g, e in zip(got, exp)), f
    assert np.array_equal(naive_start(sp), ref.naive_start(sp))
    nlp = TowerObjective().build(ks, geo, sp)
    target, indices, indptr = ref.csr_pattern(nlp)
    got_target, nnz, got_indices, got_indptr = nlp._pattern
    assert np.array_equal(got_target, target) and nnz == indices.size
    assert np.array_equal(got_indices, indices) and np.array_equal(got_indptr, indptr)


def test_packing_conflicts_and_mismatches_equal_the_reference():
    """Structural rejections, with messages, on structures where both occur."""
    from hybrid.lgp.level1.stable import packing_conflicts

    n_mis = n_pack = 0
    for seed in range(8):
        for n in (8, 20, 45):
            sp = build_space(*random_tower(np.random.default_rng(seed), n))
            got = packing_conflicts(sp)
            assert got == ref.packing_conflicts(sp)
            n_mis += bool(sp.mismatch)
            n_pack += bool(got)
    assert n_mis > 0 and n_pack > 0


def test_depths_match_the_structure_and_cycles_are_refused():
    from hybrid.lgp.level1.space import _depths

    rng = np.random.default_rng(3)
    for n in (1, 5, 40):
        ks, _ = random_tower(rng, n)
        names = set(ks.depth)
        assert _depths(names, ks.supports) == ks.depth
    # a supporter listed before the object it rests on (the order that fooled a naive stack)
    sup = {"x": ("b", "a"), "a": ("b",), "b": ()}
    assert _depths({"x", "a", "b"}, sup) == {"b": 1, "a": 2, "x": 3}
    with pytest.raises(ValueError, match="cycle"):
        _depths({"p", "q"}, {"p": ("q",), "q": ("p",)})
    with pytest.raises(ValueError, match="cycle"):
        exclusive_membership([(2,), (0,), (1,)])


def test_terms_from_the_recent_phi_equal_a_fresh_evaluation():
    ks, geo = random_tower(np.random.default_rng(7), 15)
    obj = TowerObjective()
    nlp = obj.build(ks, geo)
    x = nlp.initial() + 0.01
    nlp.evaluate(x)
    cached = nlp.terms(x)
    fresh = obj.build(ks, geo).terms(x)  # a new NLP: nothing cached
    assert cached == fresh
    phi, _ = nlp.evaluate(x)
    phi[:] = 1e9  # a caller scribbling on the returned phi does not reach the cache
    assert nlp.terms(x) == fresh


@pytest.mark.parametrize("seed", range(6))
def test_stability_evaluate_equals_the_masked_reference(seed):
    rng = np.random.default_rng(seed)
    sp = build_space(*random_tower(rng, 45))
    blk = StabilityBlock(sp)
    assert set(blk.kind.tolist()) == {0, 1, 2}
    for _ in range(3):
        P = sp.P0.copy()
        P[:, :2] += rng.normal(0.0, 0.05, (sp.n, 2))
        yaw = sp.yaw0 + rng.normal(0.0, 0.5, sp.n)
        phi, vals = blk.evaluate(P, yaw)
        phi_r, vals_r = ref.stability_evaluate(blk, P, yaw)
        assert np.array_equal(phi, phi_r) and np.array_equal(vals, vals_r)


@pytest.mark.parametrize("seed", range(4))
def test_separation_pieces_equal_the_per_pair_patterns(seed):
    from hybrid.lgp.level1.blocks import _SEPARATION_PATTERNS, SeparationBlock

    sp = build_space(*random_tower(np.random.default_rng(seed), 30))
    blk = next(b for b in stable_structure_blocks(sp, StructureParams()) if isinstance(b, SeparationBlock))
    box = sp.code[blk.ab] == 0
    kinds = list(zip(box[:blk.m].astype(int).tolist(), box[blk.m:].astype(int).tolist()))
    assert len(set(kinds)) >= 3  # box-box, box-disc and disc-disc pairs all occur
    sg = np.concatenate([_SEPARATION_PATTERNS[k] for k in kinds])
    pair = np.repeat(np.arange(blk.m), [len(_SEPARATION_PATTERNS[k]) for k in kinds])
    half = sp.half[blk.ab]
    assert np.array_equal(blk.pair, pair)
    assert np.array_equal(blk.hu_a, half[:blk.m, 0][pair] * sg[:, 0])
    assert np.array_equal(blk.hv_a, half[:blk.m, 1][pair] * sg[:, 1])
    assert np.array_equal(blk.hu_b, half[blk.m:, 0][pair] * sg[:, 2])
    assert np.array_equal(blk.hv_b, half[blk.m:, 1][pair] * sg[:, 3])


def test_grid_equals_the_array_formula():
    from hybrid.lgp.level1.starts import _grid

    rng = np.random.default_rng(5)
    for k in range(1, 30):
        for ax, ay in rng.uniform(-0.01, 0.4, (5, 2)).tolist():
            assert np.array_equal(_grid(k, ax, ay), ref._grid(k, np.float64(ax), np.float64(ay)))


def test_sqp_options_do_not_import_the_al_solver():
    """The SQP's options come without importing the AL solver's module (scipy.linalg
    and its linear-solver cache: ~0.13 s on the first level-1 call)."""
    import subprocess
    import sys

    code = ("import sys; from hybrid.lgp.level1.solve import level1_solver_options as f; "
            "from hybrid.komo import Algorithm; "
            "o = f('fast', Algorithm.SQP); p = f('precise', Algorithm.SQP); "
            "print(type(o).__name__, p.max_iterations, 'hybrid.komo.solver' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["SQPOptions", "300", "False"]
