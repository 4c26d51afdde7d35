"""Work units: what one sweep job is (in) and what it reports (out).

A unit is a small frozen dataclass: it names the instance (a spec, not a
loaded problem), the strategy, its options, the seed, the last level and the
time limit. :func:`execute` runs one anywhere -- a pool process, a Ray worker,
this process -- and always returns a row: an exception inside the unit becomes
``status = "failed"`` with the error text, so one bad instance never stops a
sweep. (A worker that *dies* cannot report; the executor writes that row.)

Rows are flat JSON-able dicts. ``key`` identifies a row for ``--resume``: the
instance, strategy, canonical options, seed, levels and time limit -- every
input that changes the answer. Fields that must agree between executors for
the same unit (``DETERMINISTIC``) exclude times and worker names.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from hybrid.scale.instances import InstanceSpec, scratch_dir

ROW_SCHEMA = 1
DETERMINISTIC = ("key", "status", "plan", "plan_length", "objective", "feasible", "evaluated",
                 "stop_reason")
# Level 1 repeated in another process can differ in the last bits of the objective
# (numpy's SIMD reductions depend on memory alignment), so objectives agree to this:
OBJECTIVE_RTOL = 1e-9


def rows_agree(a: dict[str, Any], b: dict[str, Any], rtol: float = OBJECTIVE_RTOL) -> bool:
    """Same deterministic fields; objectives equal to ``rtol`` (relative)."""
    for f in DETERMINISTIC:
        x, y = a.get(f), b.get(f)
        if f == "objective" and isinstance(x, float) and isinstance(y, float):
            if not math.isclose(x, y, rel_tol=rtol, abs_tol=rtol):
                return False
        elif x != y:
            return False
    return True


@runtime_checkable
class WorkUnit(Protocol):
    """What an executor runs: identifying fields and ``run() -> row``."""

    @property
    def key(self) -> str: ...

    def describe(self) -> dict[str, Any]: ...

    def run(self) -> dict[str, Any]: ...


def canonical_options(options: tuple[str, ...] | list[str]) -> str:
    """``k=v`` options sorted and joined: the same settings give the same key."""
    return ",".join(sorted(o.strip() for o in options if o.strip()))


@dataclass(frozen=True)
class PlanUnit:
    """Plan one instance with one strategy and seed (``hybrid.plan``)."""

    instance: InstanceSpec
    strategy: str
    options: tuple[str, ...] = ()
    seed: int = 0
    levels: str = "end"
    time_limit: float | None = None
    top_k: int = 5
    objective: str | None = None
    tags: tuple[tuple[str, str], ...] = field(default=())

    @property
    def key(self) -> str:
        tl = "none" if self.time_limit is None else f"{self.time_limit:g}"
        return (f"{self.instance.name}|{self.strategy}|{canonical_options(self.options)}"
                f"|seed={self.seed}|levels={self.levels}|time={tl}")

    def describe(self) -> dict[str, Any]:
        return {"key": self.key, "instance": self.instance.name, "objects": self.instance.objects,
                "source": self.instance.kind, "scene": self.instance.scene,
                "strategy": self.strategy, "options": canonical_options(self.options),
                "seed": self.seed, "levels": self.levels, "time_limit": self.time_limit,
                **dict(self.tags)}

    def run(self) -> dict[str, Any]:
        import hybrid

        t0 = time.perf_counter()
        with scratch_dir() as tmp:
            domain, problem_path, scene = self.instance.materialize(tmp)
            from hybrid.io import check_problem_size

            check_problem_size(problem_path)  # the object cap (HYBRID_MAX_OBJECTS), as in `plan`
            problem = hybrid.load(domain, problem_path, scene=scene, objective=self.objective)
        t1 = time.perf_counter()
        sol = hybrid.plan(problem, search=self.strategy, search_options=list(self.options),
                          seed=self.seed, time_limit=self.time_limit, levels=self.levels,
                          top_k=self.top_k)
        s = sol.search
        objects = self.instance.objects
        if objects is None and problem.scene is not None:
            objects = len(problem.scene.movable)
        return {"objects": objects, "plan": list(sol.plan), "plan_length": len(sol.plan),
                "objective": sol.objective, "feasible": bool(sol.feasible),
                "evaluated": s.get("evaluated"), "cache_hits": s.get("cache_hits"),
                "expanded": s.get("expanded"), "stop_reason": sol.stop_reason,
                "load_s": t1 - t0, "time_s": float(sol.time_s)}


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def failed_row(unit: Any, error: str, **extra: Any) -> dict[str, Any]:
    """The row for a unit that did not finish (raised, or its worker died)."""
    row = {"schema": ROW_SCHEMA, **_describe(unit), "status": "failed", "error": error,
           "plan": None, "plan_length": None, "objective": None, "feasible": False,
           "evaluated": None, "stop_reason": None}
    row.update(extra)
    return row


def _describe(unit: Any) -> dict[str, Any]:
    try:
        return dict(unit.describe())
    except Exception as exc:  # noqa: BLE001 -- a broken unit still gets a row
        return {"key": repr(unit), "describe_error": repr(exc)}


def execute(unit: Any) -> dict[str, Any]:
    """Run ``unit`` here and return its row; never raises for the unit's own errors.

    Numeric libraries are limited to one thread per worker: a sweep's
    parallelism is across processes, and n workers x m BLAS threads on n cores
    only thrash.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            out = unit.run()
    except Exception as exc:  # noqa: BLE001 -- the unit's error becomes a failed row, not a dead sweep
        tb = traceback.format_exc(limit=-3)
        return failed_row(unit, f"{type(exc).__name__}: {exc}", traceback=tb,
                          wall_s=time.perf_counter() - t0, worker=_worker_name())
    row = {"schema": ROW_SCHEMA, **_describe(unit), "status": "ok", "error": None}
    row.update(out)
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0  # wall_s >> cpu_s: the core was shared
    row["worker"] = _worker_name()
    return row
