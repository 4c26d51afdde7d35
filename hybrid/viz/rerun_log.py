"""A rerun recording of a whole run, written as an observer.

The logger only *receives* what search and the optimizers emit; it never feeds
anything back, so planning gives identical results with or without it. Any
failure inside rerun is swallowed after one warning: a broken viewer must not
break a plan.

Timelines (``set_time`` is sticky in rerun, so each phase resets the others):

- ``search``    sequence = candidate index; the candidate's action sequence as
  text, its end-state object transforms, its score and the best-so-far as scalars,
  pruned/failed candidates marked in the text log;
- ``keyframe``  sequence = switch index; robot and objects at each keyframe;
- ``path``      sequence = time step; robot and objects along the full path;
- ``solver``    sequence = outer iteration; cost and violations per level.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Any, Mapping

import numpy as np

TIMELINES = ("search", "keyframe", "path", "solver")


def _xyzw(q_wxyz: np.ndarray) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


class ObservedBackend:
    """Wraps a backend so every level-1 result reaches ``observer`` as an
    ``end-state`` event (with poses), without extra backend calls: the inner
    backend's counters stay exactly what they would be without logging."""

    def __init__(self, inner: Any, observer: Any, task: Any) -> None:
        self.inner, self.observer, self.task = inner, observer, task
        self.name = getattr(inner, "name", "backend")

    def end_state(self, skeleton):
        res = self.inner.end_state(skeleton)
        self.observer({"kind": "end-state", "result": res,
                       "actions": [self.task.action_name(a) for a in skeleton]})
        return res

    def keyframes(self, skeleton, end):
        return self.inner.keyframes(skeleton, end)

    def path(self, skeleton, keyframes):
        return self.inner.path(skeleton, keyframes)

    def stats(self):
        return self.inner.stats()


class RerunLogger:
    """Write a .rrd file (``path``) or stream to a spawned viewer (``spawn=True``).

    The file is written to a temporary file beside ``path`` and renamed over it in
    :meth:`close`, like the JSON report: an existing recording is replaced only by a
    complete one (a kill used to leave a truncated file that fails ``rerun rrd
    verify``), and a kill leaves only the temporary file, which the next run's
    output check removes (:func:`hybrid.io.remove_stale_temps`)."""

    def __init__(self, path: str | Path | None = None, *, spawn: bool = False,
                 recording_id: str = "hybrid") -> None:
        import rerun as rr

        self._rr = rr
        self.rec = rr.RecordingStream("hybrid", recording_id=recording_id)
        self.path = Path(path) if path else None
        self._ok = True
        self._candidates = 0
        self._best = -np.inf
        self._solver_steps: dict[str, int] = {}
        self._tmp: Path | None = None
        if self.path is not None:
            import os

            from hybrid.io import temp_beside

            fd, self._tmp = temp_beside(self.path)
            os.close(fd)
            self.rec.save(str(self._tmp))
        elif spawn:
            self.rec.spawn()

    # -- safety -----------------------------------------------------------------
    def _guard(self, fn, *args, **kw) -> None:
        if not self._ok:
            return
        try:
            fn(*args, **kw)
        except Exception as exc:  # pragma: no cover - depends on rerun internals
            self._ok = False
            warnings.warn(f"rerun logging disabled after an error: {exc}", stacklevel=2)

    def _time(self, timeline: str, i: int) -> None:
        self.rec.reset_time()
        self.rec.set_time(timeline, sequence=int(i))

    # -- world ------------------------------------------------------------------
    def log_scene(self, scene: Any) -> None:
        """Static shapes (at the origin of each object's entity) + initial poses."""
        self._guard(self._log_scene, scene)

    def _log_scene(self, scene: Any) -> None:
        rr = self._rr
        for name, obj in scene.objects.items():
            color = getattr(obj, "color", None)
            rgb = [int(255 * c) if max(color) <= 1.0 else int(c) for c in color][:3] if color is not None else None
            ent = f"world/objects/{name}"
            if obj.shape == "box":
                arch = rr.Boxes3D(half_sizes=[[s / 2 for s in obj.size]], colors=rgb and [rgb],
                                  fill_mode="solid", labels=[name])
            else:
                r, h = obj.size[0], obj.size[1]
                arch = rr.Cylinders3D(lengths=[h], radii=[r], colors=rgb and [rgb],
                                      fill_mode="solid", labels=[name])
            self.rec.log(f"{ent}/shape", arch, static=True)
        robot = getattr(scene, "robot", None)
        for j in getattr(robot, "joints", ()):  # link shapes, in their joint frame
            for k, sh in enumerate(j.shapes):
                ent = f"world/robot/{j.name}/shape{k}"
                rgb = [int(255 * c) for c in sh.color[:3]]
                self.rec.log(ent, rr.Transform3D(translation=np.asarray(sh.origin.t, float),
                                                 mat3x3=np.asarray(sh.origin.R, float)), static=True)
                if sh.shape == "box":
                    arch = rr.Boxes3D(half_sizes=[[v / 2 for v in sh.size]], colors=[rgb], fill_mode="solid")
                else:
                    arch = rr.Cylinders3D(lengths=[sh.size[1]], radii=[sh.size[0]], colors=[rgb],
                                          fill_mode="solid")
                self.rec.log(f"{ent}/geom", arch, static=True)
        initial = {n: np.r_[o.position, o.quaternion] for n, o in scene.objects.items()}
        for tl in ("search", "keyframe", "path"):
            self._time(tl, 0)
            self._log_poses(initial)
        self._initial = initial

    def _log_poses(self, poses: Mapping[str, np.ndarray]) -> None:
        rr = self._rr
        for name in sorted(poses):
            p = np.asarray(poses[name], dtype=float)
            ent = f"world/objects/{name}" if not name.startswith("robot") else f"world/{name}"
            if p.shape[0] >= 7:
                self.rec.log(ent, rr.Transform3D(translation=p[:3], quaternion=rr.Quaternion(xyzw=_xyzw(p[3:7]))))
            else:
                self.rec.log(ent, rr.Transform3D(translation=p[:3]))

    # -- search events ----------------------------------------------------------
    def __call__(self, event: Any) -> None:
        self._guard(self._on_event, event)

    def _on_event(self, event: Any) -> None:
        rr = self._rr
        kind = getattr(event, "kind", None) or (event.get("kind") if isinstance(event, dict) else None)
        get = (lambda k, d=None: event.get(k, d)) if isinstance(event, dict) else (lambda k, d=None: getattr(event, k, d))
        if kind == "end-state":
            self._candidates += 1
            i = self._candidates
            self._time("search", i)
            result = get("result")
            score = float(getattr(result, "score", get("score", np.nan)) if result is not None else get("score", np.nan))
            names = get("actions") or []
            feasible = bool(getattr(result, "feasible", True)) if result is not None else True
            tag = "" if feasible else " [infeasible]"
            self.rec.log("search/candidates", rr.TextLog(f"#{i} score={score:.4g}{tag}: " + " ".join(names),
                                                         level="INFO" if feasible else "WARN"))
            if np.isfinite(score):
                self.rec.log("search/score", rr.Scalars(score))
                if feasible and score > self._best:
                    self._best = score
            if np.isfinite(self._best):
                self.rec.log("search/best", rr.Scalars(self._best))
            poses = getattr(result, "poses", None) if result is not None else None
            if poses:
                self._log_poses(poses)
        elif kind == "refined":  # a candidate after levels 2/3, with its outcome
            self._time("search", self._candidates)
            ok = get("outcome") == "feasible"
            names = get("actions") or []
            why = f" ({get('status')})" if get("status") else ""
            self.rec.log("search/refined", rr.TextLog(
                f"candidate {get('index')} score={float(get('score')):.4g}: {get('outcome')}{why}"
                + (": " + " ".join(names) if names else ""), level="INFO" if ok else "WARN"))
        elif kind in ("pruned", "failed"):
            self._time("search", self._candidates)
            reason = get("reason", "")
            names = get("actions")
            if names:
                reason = f"{reason}: {' '.join(names)}"
            self.rec.log("search/candidates", rr.TextLog(f"{kind}: {reason}", level="WARN"))
        elif kind in ("solver",):  # per outer iteration of an optimizer
            level = str(get("level", "nlp"))
            k = self._solver_steps.get(level, 0)
            self._solver_steps[level] = k + 1
            self._time("solver", k)
            for key in ("sos", "max_eq", "max_ineq"):
                v = get(key)
                if v is not None and np.isfinite(v):
                    self.rec.log(f"solver/{level}/{key}", rr.Scalars(float(v)))

    # -- solution ---------------------------------------------------------------
    def log_solution(self, solution: Any, violations: list[tuple[int, str]] | None = None) -> None:
        """The keyframes and path of ``solution``; ``violations`` (path step, text) from
        the validator are marked on the path timeline where they happen."""
        self._violations = list(violations or [])
        self._guard(self._log_solution, solution)

    def _log_solution(self, solution: Any) -> None:
        rr = self._rr
        kf = getattr(solution, "keyframes", None)
        if kf is not None and getattr(kf, "poses", None):
            for i, poses in enumerate(kf.poses):
                self._time("keyframe", i)
                self._log_poses(poses)
        path = getattr(solution, "path", None)
        if path is not None and getattr(path, "poses", None):
            grip = []
            for i, poses in enumerate(path.poses):
                self._time("path", i)
                self._log_poses(poses)
                g = next((poses[k] for k in sorted(poses) if "gripper" in k), None)
                if g is not None:
                    grip.append(np.asarray(g)[:3])
            if grip:
                ok = bool(getattr(path, "feasible", True))
                self.rec.log("world/gripper_trace", rr.LineStrips3D(
                    [np.array(grip)], colors=[[60, 160, 60] if ok else [220, 40, 40]]), static=True)
            if not getattr(path, "feasible", True):
                self._time("path", 0)
                self.rec.log("path/status", rr.TextLog(f"path INFEASIBLE: {path.status}", level="ERROR"))
        for step, reason in getattr(self, "_violations", []):
            self._time("path", int(step))
            self.rec.log("path/violations", rr.TextLog(reason, level="ERROR"))
        for level in ("keyframes", "path"):  # solver cost and violations per outer iteration
            hist = getattr(getattr(solution, level, None), "history", None) or []
            for i, h in enumerate(hist):
                self._time("solver", i)
                for key in ("sos", "max_eq", "max_ineq"):
                    v = h.get(key)
                    if v is not None and np.isfinite(v):
                        self.rec.log(f"solver/{level}/{key}", rr.Scalars(float(v)))
        plan = getattr(solution, "plan", None)
        if plan:
            self.rec.log("plan", rr.TextDocument("\n".join(plan)), static=True)

    def close(self) -> None:
        """Finish the recording and (for a file) move it into place. Raises OSError
        when the file cannot be put there (the caller reports where it could not go);
        the temporary file is removed then."""
        if self._ok:
            try:
                self.rec.flush()
                self.rec.disconnect()  # finalizes the file (footer/manifest)
            except Exception:  # pragma: no cover
                print("hybrid: warning: could not flush the rerun recording", file=sys.stderr)
        tmp, self._tmp = self._tmp, None
        if tmp is not None and self.path is not None:
            from hybrid.io import commit_temp

            try:
                commit_temp(tmp, self.path)
            except BaseException:
                self.discard(tmp)
                raise

    def discard(self, tmp: Path | None = None) -> None:
        """Remove the unfinished temporary file (a run that cannot write its outputs)."""
        tmp = tmp or self._tmp
        self._tmp = None
        if tmp is not None:
            try:
                tmp.unlink()
            except OSError:
                pass


def read_back(path: str | Path) -> dict[str, set[str]]:
    """Entity path -> timelines it has data on (static data: ``'static'``); for tests."""
    from rerun.chunk import RrdReader

    out: dict[str, set[str]] = {}
    for chunk in RrdReader(str(path)).stream():
        ent = str(chunk.entity_path)
        tls = set(chunk.timeline_names) if not chunk.is_static else {"static"}
        out.setdefault(ent, set()).update(tls)
    return out
