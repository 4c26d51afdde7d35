"""The result of a run, and its JSON report (schema: docs/report.md).

A :class:`Solution` is plain data so the CLI, the API and the validator agree on
one shape. ``feasible`` is True only when every level that was run is feasible
by its strict per-constraint tolerances; an infeasible result is reported as
such, never as a solution.

Schema 2 writes motion as arrays: joint names once, q as T x n numbers, and each
object's pose only on the rows where it changes (:func:`object_tracks`). Why: a
dict of named poses per path slice (schema 1) made a 20-object tower's report
17.7 MB, almost all of it objects standing still and robot links that forward
kinematics of q gives anyway. ``detail=True`` adds the per-slice poses back.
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

SCHEMA_VERSION = 2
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


def object_tracks(slices: list[dict[str, np.ndarray]]) -> dict[str, Any]:
    """Per-slice poses -> the objects' poses where they change, losslessly.

    ``names`` (every object, sorted), ``start`` (their poses in row 0, in that order)
    and ``moves``: one entry per run of consecutive rows on which an object's pose
    differs from the row before, ``{"object", "rows": [first, last], "poses"}``. An
    object is at its last listed pose until its next move: the held object and the
    place that ends its carry. ``robot/<frame>`` entries are left out (forward
    kinematics of q gives them)."""
    if not slices:
        return {"names": [], "start": [], "moves": []}
    names = sorted(k for k in slices[0] if not k.startswith("robot/"))
    if not names:
        return {"names": [], "start": [], "moves": []}
    P = np.array([[np.asarray(d[n], float).ravel() for n in names] for d in slices])  # (T, O, 7)
    changed = np.any(P[1:] != P[:-1], axis=2)  # (T-1, O): row t+1 differs from row t
    moves: list[dict[str, Any]] = []
    for i in np.flatnonzero(changed.any(axis=0)):
        rows = np.flatnonzero(changed[:, i]) + 1
        for run in np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1):
            a, b = int(run[0]), int(run[-1])
            moves.append({"object": names[i], "rows": [a, b], "poses": P[a:b + 1, i].tolist()})
    moves.sort(key=lambda m: (m["rows"][0], m["object"]))
    return {"names": names, "start": P[0].tolist(), "moves": moves}


def _column_names(p: PathResult, n: int) -> list[str]:
    """One name per column of q: the backend's ``dof_names``, else its joint names when
    they are one per column, else ``q0`` ... (a backend that names nothing)."""
    for names in (getattr(p, "dof_names", None), getattr(p, "joint_names", None)):
        if names and len(names) == n:
            return [str(v) for v in names]
    return [f"q{i}" for i in range(n)]


def _rows(a: Any) -> list | None:
    return None if a is None else np.asarray(a, float).tolist()


def _keyframes_json(kf: KeyframesResult, detail: bool) -> dict[str, Any]:
    doc: dict[str, Any] = {"q": np.asarray(kf.q).tolist(), "objects": object_tracks(kf.poses)}
    if detail:
        doc["poses"] = [_poses_json(p) for p in kf.poses]
    return doc


def _path_json(p: PathResult, detail: bool) -> dict[str, Any]:
    q = np.asarray(p.q, float)
    n = q.shape[1] if q.ndim == 2 else 0
    doc: dict[str, Any] = {
        "joint_names": _column_names(p, n),
        "robot_dofs": [int(c) for c in (getattr(p, "robot_dofs", None) or [])],
        "q": q.tolist(),
        "t": _rows(getattr(p, "times", None)),
        "qd": _rows(getattr(p, "velocities", None)),
        "qdd": _rows(getattr(p, "accelerations", None)),
        "steps_per_phase": int(p.steps_per_phase),
        "phase_steps": [int(v) for v in p.phase_steps],
        "held": list(p.held),
        "phases": list(p.phases),
        "objects": object_tracks(p.poses),
    }
    if detail:
        doc["poses"] = [_poses_json(s) for s in p.poses]
    return doc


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

    def to_json(self, detail: bool = False) -> dict[str, Any]:
        """The report (docs/report.md). ``detail`` adds every object's and robot link's
        pose per keyframe and path slice (``poses``), several MB for a large tower."""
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
            "keyframes": None if self.keyframes is None else _keyframes_json(self.keyframes, detail),
            "path": None if self.path is None else _path_json(self.path, detail),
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


# module -> its distribution (what importlib.metadata knows it by)
_DISTRIBUTIONS = {"numpy": "numpy", "scipy": "scipy", "unified_planning": "unified-planning",
                  "cvxpy": "cvxpy", "clarabel": "clarabel", "fcl": "python-fcl",
                  "rerun": "rerun-sdk"}


def versions() -> dict[str, str]:
    """Versions of the libraries that shape a result. From the installed metadata,
    not by importing: importing rerun and cvxpy just for a version string cost 1.3 s
    after a time-limited run, outside its budget."""
    from importlib import metadata

    out = {"hybrid": __version__, "python": sys.version.split()[0], "platform": platform.platform()}
    for mod, dist in _DISTRIBUTIONS.items():
        m = sys.modules.get(mod)
        if m is not None and getattr(m, "__version__", None):
            out[mod] = str(m.__version__)
            continue
        try:
            out[mod] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            alt = {"cvxpy": "cvxpy-base"}.get(mod)
            try:
                out[mod] = metadata.version(alt) if alt else "missing"
            except metadata.PackageNotFoundError:
                out[mod] = "missing"
    return out
