"""The result of a run, and its JSON report (schema: docs/report.md).

A :class:`Solution` is plain data so the CLI, the API and the validator agree on
one shape. ``feasible`` is True only when every level that was run is feasible
by its strict per-constraint tolerances; an infeasible result is reported as
such, never as a solution.
"""

from __future__ import annotations

import platform
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid import __version__
from hybrid.io import to_jsonable
from hybrid.lgp.backend import EndStateResult, KeyframesResult, LevelResult, PathResult

SCHEMA_VERSION = 1
LEVELS = ("end", "keyframes", "path")


def _level_json(r: LevelResult | None) -> dict[str, Any] | None:
    if r is None:
        return None
    return {
        "feasible": bool(r.feasible),
        "cost": float(r.cost),
        "max_eq": float(r.max_eq),
        "max_ineq": float(r.max_ineq),
        "time_s": float(r.time_s),
        "iterations": int(r.iterations),
        "evaluations": int(r.evaluations),
        "status": r.status,
    }


def _poses_json(poses: dict[str, np.ndarray]) -> dict[str, list[float]]:
    return {k: [float(v) for v in np.asarray(p).ravel()] for k, p in sorted(poses.items())}


@dataclass
class Solution:
    plan: list[str]
    skeleton: list[int]
    levels_run: tuple[str, ...]
    end: EndStateResult | None = None
    keyframes: KeyframesResult | None = None
    path: PathResult | None = None
    search: dict[str, Any] = field(default_factory=dict)
    inputs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    command: list[str] = field(default_factory=list)
    time_s: float = 0.0
    stop_reason: str = ""
    tried: list[dict[str, Any]] = field(default_factory=list)  # candidates refined and why they failed

    @property
    def feasible(self) -> bool:
        results = {"end": self.end, "keyframes": self.keyframes, "path": self.path}
        ran = [results[lv] for lv in self.levels_run]
        return bool(self.plan is not None and ran and all(r is not None and r.feasible for r in ran))

    @property
    def objective(self) -> float | None:
        return None if self.end is None else float(self.end.score)

    def to_json(self) -> dict[str, Any]:
        end = self.end
        doc: dict[str, Any] = {
            "schema": SCHEMA_VERSION,
            "plan": list(self.plan),
            "feasible": self.feasible,
            "objective": self.objective,
            "objective_terms": {} if end is None else {k: float(v) for k, v in end.terms.items()},
            "reward": None if end is None else float(end.reward),
            "levels": {
                "end": _level_json(end),
                "keyframes": _level_json(self.keyframes),
                "path": _level_json(self.path),
            },
            "levels_run": list(self.levels_run),
            "final_poses": {} if end is None else _poses_json(end.poses),
            "keyframes": None if self.keyframes is None else {
                "q": np.asarray(self.keyframes.q).tolist(),
                "poses": [_poses_json(p) for p in self.keyframes.poses],
            },
            "path": None if self.path is None else {
                "q": np.asarray(self.path.q).tolist(),
                "steps_per_phase": int(self.path.steps_per_phase),
                "poses": [_poses_json(p) for p in self.path.poses],
            },
            "search": dict(self.search),
            "tried": list(self.tried),
            "stop_reason": self.stop_reason,
            "time_s": float(self.time_s),
            "inputs": dict(self.inputs),
            "seed": int(self.seed),
            "command": list(self.command),
            "versions": versions(),
        }
        return to_jsonable(doc)


_DISTRIBUTIONS = {"numpy": "numpy", "scipy": "scipy", "unified_planning": "unified-planning",
                  "cvxpy": "cvxpy", "clarabel": "clarabel", "fcl": "python-fcl",
                  "rerun": "rerun-sdk"}


def versions() -> dict[str, str]:
    """Versions of the packages results depend on, read from their installed metadata
    (importing cvxpy or rerun only to ask costs seconds)."""
    from importlib import metadata

    out = {"hybrid": __version__, "python": sys.version.split()[0], "platform": platform.platform()}
    for mod, dist in _DISTRIBUTIONS.items():
        m = sys.modules.get(mod)
        v = getattr(m, "__version__", None) if m is not None else None
        if v is None:
            try:
                v = metadata.version(dist)
            except metadata.PackageNotFoundError:
                v = "missing"
        out[mod] = str(v)
    return out
