"""Local process pool: rows for every unit, failures as rows, deaths survived."""

from __future__ import annotations

import pytest

from hybrid.errors import InputError
from hybrid.scale.executor import InlineExecutor, LocalExecutor, make_executor
from hybrid.scale.testing import FaultUnit
from hybrid.scale.units import execute, rows_agree


def _by_key(rows):
    out = {r["key"]: r for r in rows}
    assert len(out) == len(rows), "one row per unit"
    return out


def test_raise_exit_kill_are_failed_rows_and_the_sweep_goes_on():
    units = [FaultUnit("a", "ok", 1, delay=0.2), FaultUnit("k", "kill", 2, delay=0.1),
             FaultUnit("b", "ok", 3, delay=0.2), FaultUnit("x", "exit", 4),
             FaultUnit("c", "ok", 5), FaultUnit("r", "raise", 6), FaultUnit("d", "ok", 7)]
    with LocalExecutor(2) as ex:
        rows = _by_key(list(ex.map_unordered(units)))
        restarts = ex.restarts
    assert set(rows) == {u.key for u in units}
    for u in units:
        r = rows[u.key]
        if u.mode == "ok":
            assert r["status"] == "ok" and r["value"] == 2 * u.value, r.get("error")
        else:
            assert r["status"] == "failed", r
    assert "raised on purpose" in rows[units[5].key]["error"]
    assert "ValueError" in rows[units[5].key]["error"]
    for i in (1, 3):
        assert "worker process died" in rows[units[i].key]["error"]
    assert restarts >= 2  # one fresh pool per death


def test_submit_returns_a_future_of_the_row():
    with LocalExecutor(1) as ex:
        row = ex.submit(FaultUnit("s", "ok", 21)).result(timeout=60)
    assert row["status"] == "ok" and row["value"] == 42


def test_pool_matches_in_process_on_a_real_sweep(small_units, pooled_rows):
    inline = _by_key(list(InlineExecutor().map_unordered(small_units)))
    assert set(inline) == set(pooled_rows) == {u.key for u in small_units}
    for k, r in inline.items():
        assert r["status"] == "ok", r
        assert r["plan"] and r["objective"] is not None
        assert rows_agree(r, pooled_rows[k]), (r, pooled_rows[k])
    assert all(r["executor"] == "local" for r in pooled_rows.values())


def test_execute_catches_a_bad_instance():
    from hybrid.scale.instances import InstanceSpec
    from hybrid.scale.units import PlanUnit

    u = PlanUnit(InstanceSpec("nope", "files", domain="/nonexistent/d.pddl",
                              problem="/nonexistent/p.pddl"), "mcts")
    row = execute(u)
    assert row["status"] == "failed" and row["key"] == u.key and row["error"]


def test_bad_executor_arguments():
    with pytest.raises(InputError):
        make_executor("spark")
    with pytest.raises(InputError):
        LocalExecutor(0)
    with pytest.raises(InputError):
        make_executor("local", 2, address="auto")


def test_ray_missing_is_an_input_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(InputError, match="hybrid\\[ray\\]"):
        make_executor("ray", 2)


def test_unit_past_the_timeout_is_a_failed_row_and_the_rest_finish():
    with LocalExecutor(2) as ex:
        warm = list(ex.map_unordered([FaultUnit("w1", "ok", 1, delay=0.2),
                                      FaultUnit("w2", "ok", 2, delay=0.2)]))
        assert all(r["status"] == "ok" for r in warm)
        ex.timeout = 3.0  # on a warm pool: the clock is the unit's, not the spawn's
        units = [FaultUnit("slow", "ok", 3, delay=120), FaultUnit("c", "ok", 4),
                 FaultUnit("d", "ok", 5)]
        rows = _by_key(list(ex.map_unordered(units)))
    assert rows[units[0].key]["status"] == "failed"
    assert "timed out after 3 s" in rows[units[0].key]["error"]
    assert rows[units[1].key]["value"] == 8 and rows[units[2].key]["value"] == 10
    with pytest.raises(InputError):
        LocalExecutor(2, timeout=0)
