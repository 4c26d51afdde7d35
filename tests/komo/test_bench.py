"""`hybrid bench komo` rows and input checks (a one-object keyframes run: fast)."""

from __future__ import annotations

import pytest

from hybrid.bench import komo, parse_args
from hybrid.errors import InputError


def test_keyframes_row_has_the_contract_fields():
    rows = komo.run(parse_args(komo, objects=[1], repeats=1, levels=["keyframes"]))
    assert len(rows) == 1
    r = rows[0]
    for key in ("objects", "level", "steps", "time_s", "max_eq", "max_ineq", "feasible"):
        assert key in r
    assert r["objects"] == 1 and r["level"] == "keyframes" and r["steps"] == 2
    assert r["feasible"] is True and r["max_eq"] <= 1e-3 and r["max_ineq"] <= 1e-3
    assert r["min_dist"] >= 0.0


def test_bad_arguments_are_input_errors():
    with pytest.raises(InputError):
        komo.run(parse_args(komo, objects=[0], repeats=1))
    with pytest.raises(InputError):
        komo.run(parse_args(komo, objects=[1], repeats=0))
