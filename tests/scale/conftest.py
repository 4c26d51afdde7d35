"""Shared fixtures for the scale tests: a small real sweep (towers of 4-6 pieces,
a few MCTS rollouts) cheap enough to run on two executors."""

from __future__ import annotations

import pytest

from hybrid.scale.instances import parse_instances
from hybrid.scale.sweep import SweepConfig, build_units


@pytest.fixture(scope="session")
def small_units():
    inst = parse_instances(["tower:4-6"], count=2, first_seed=0)
    cfg = SweepConfig(instances=inst, strategies=["mcts"], seeds=[0],
                      common_options=("rollouts=6",), levels="end")
    return build_units(cfg)


@pytest.fixture(scope="session")
def pooled_rows(small_units):
    """The small sweep's rows from the local pool (2 workers), keyed by unit key."""
    from hybrid.scale.executor import LocalExecutor

    with LocalExecutor(2) as ex:
        rows = list(ex.map_unordered(small_units))
    out = {r["key"]: r for r in rows}
    assert len(out) == len(rows) == len(small_units)
    return out
