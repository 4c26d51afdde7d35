"""Scale-out: sweeps over instances x strategies x seeds, and parallel search.

The pieces, each small and replaceable:

- :mod:`hybrid.scale.units` -- a *work unit* is a small picklable dataclass
  (instance spec, strategy, options, seed, levels, time limit) whose ``run()``
  returns one result row (a JSON-able dict). Units carry file *paths* or a
  generator spec, never loaded problems, so shipping one costs a few hundred bytes.
- :mod:`hybrid.scale.executor` -- the :class:`Executor` protocol
  (``submit`` / ``map_unordered``) and :class:`LocalExecutor`, a standard-library
  process pool (the default) that survives a worker being killed.
- :mod:`hybrid.scale.ray_executor` -- :class:`RayExecutor`, the same protocol on
  Ray (``pip install hybrid[ray]``), local or on a cluster (``address``).
- :mod:`hybrid.scale.sweep` -- the sweep runner: rows streamed to JSON lines as
  they finish, resume, summary table (:mod:`hybrid.scale.summary`).
- :mod:`hybrid.scale.parallel` -- the worker processes of ``mcts-parallel``
  (the strategy itself, root-parallel MCTS with a merged level-1 cache, is
  :mod:`hybrid.search.mcts_parallel`, beside the other strategies).

Nothing here imports Ray unless :class:`RayExecutor` is asked for.
"""

from __future__ import annotations

from typing import Any

_LAZY = {
    "Executor": "hybrid.scale.executor",
    "LocalExecutor": "hybrid.scale.executor",
    "make_executor": "hybrid.scale.executor",
    "RayExecutor": "hybrid.scale.ray_executor",
    "InstanceSpec": "hybrid.scale.instances",
    "parse_instances": "hybrid.scale.instances",
    "PlanUnit": "hybrid.scale.units",
    "WorkUnit": "hybrid.scale.units",
    "execute": "hybrid.scale.units",
    "SweepConfig": "hybrid.scale.sweep",
    "run_sweep": "hybrid.scale.sweep",
    "build_units": "hybrid.scale.sweep",
    "summarize": "hybrid.scale.summary",
    "ParallelMCTS": "hybrid.search.mcts_parallel",
}

__all__ = [
    "Executor", "InstanceSpec", "LocalExecutor", "ParallelMCTS", "PlanUnit", "RayExecutor",
    "SweepConfig", "WorkUnit", "build_units", "execute", "make_executor", "parse_instances",
    "run_sweep", "summarize",
]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'hybrid.scale' has no attribute '{name}'")
    import importlib

    return getattr(importlib.import_module(mod), name)
