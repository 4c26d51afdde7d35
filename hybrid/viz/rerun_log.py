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
- ``solver``    sequence = outer iteration; cost and violations of every
  candidate levels 2/3 tried (``solver/<level>/candidate<k>/<metric>``, k as in
  the report's ``tried`` and the ``search/refined`` log).

Before any candidate, every timeline shows the scene at its start and the robot
at home (its link transforms are logged at step 0 of each), so scrubbing the
search timeline shows the robot where it stands, not at the origin. A default
blueprint (the 3-D view, the search score plot, the candidate log, the solver
plots) goes with the recording, so the viewer opens on a layout made for it.
Each recording is named for its problem: application id ``hybrid <problem>``,
and a recording id unique per run (:func:`run_ids`), so two runs never merge.
"""

from __future__ import annotations

import sys
import time
import uuid
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hybrid.lgp.backend import (
    BackendProxy,
    EndStateResult,
    KeyframesResult,
    PathResult,
)
from hybrid.search.events import EndStateSolved, LevelTrace, Pruned, Refined, SearchEvent

Observer = Callable[[SearchEvent], None]

TIMELINES = ("search", "keyframe", "path", "solver")
BASE_VISUAL = (0.22, 0.06)  # m: radius, height of the disc drawn for a planar base (no collision)


def run_ids(problem: str | Path, seed: int = 0) -> tuple[str, str]:
    """(application id, recording id) for a run of ``problem`` (a path or a name).

    The application id names the problem, so the viewer groups runs of one problem;
    the recording id adds the seed, the time and a random part, so no two runs get
    the same id (rerun merges recordings with equal ids into one)."""
    stem = Path(str(problem)).stem or "problem"
    stamp = time.strftime("%Y%m%dT%H%M%S")
    return f"hybrid {stem}", f"{stem}-seed{seed}-{stamp}-{uuid.uuid4().hex[:8]}"


def blueprint() -> Any:
    """The layout the viewer opens with: the scene large, beside it the search score,
    the candidates' log and the solver plots."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/world", name="scene"),
                rrb.TextLogView(origin="/path", name="path status"),
                row_shares=[4, 1]),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/search", contents=["/search/score", "/search/best"],
                                   name="search score"),
                rrb.TextLogView(origin="/search", name="candidates"),
                rrb.TimeSeriesView(origin="/solver/keyframes", name="solver: keyframes"),
                rrb.TimeSeriesView(origin="/solver/path", name="solver: path"),
                rrb.TextDocumentView(origin="/plan", name="plan")),
            column_shares=[3, 2]),
        collapse_panels=False)


def _xyzw(q_wxyz: np.ndarray) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


class ObservedBackend(BackendProxy):
    """Wraps a backend so every level-1 result reaches ``observer`` as an
    :class:`EndStateSolved` event (with poses) and every level-2/3 solve as a
    :class:`LevelTrace`, without extra backend calls: the inner backend's counters
    stay exactly what they would be without logging, and what else it declares
    (``build_order``) is forwarded, so a recorded run plans what an unrecorded one does."""

    def __init__(self, inner: Any, observer: Observer) -> None:
        super().__init__(inner)
        self.observer = observer
        self._candidate = 0  # levels 2/3 run candidate by candidate, keyframes first

    def end_state(self, skeleton: Sequence[int]) -> EndStateResult:
        res = self.inner.end_state(skeleton)
        self.observer(EndStateSolved(tuple(skeleton), res))
        return res

    def keyframes(self, skeleton: Sequence[int], end: EndStateResult) -> KeyframesResult:
        self._candidate += 1
        res = self.inner.keyframes(skeleton, end)
        self._trace("keyframes", res)
        return res

    def path(self, skeleton: Sequence[int], keyframes: KeyframesResult) -> PathResult:
        res = self.inner.path(skeleton, keyframes)
        self._trace("path", res)
        return res

    def _trace(self, level: str, res: KeyframesResult | PathResult) -> None:
        self.observer(LevelTrace(level, max(1, self._candidate), tuple(res.history), bool(res.feasible)))


class RerunLogger:
    """Write a .rrd file (``path``) or stream to a spawned viewer (``spawn=True``).

    The file is written to a temporary file beside ``path`` and renamed over it in
    :meth:`close`, like the JSON report: an existing recording is replaced only by a
    complete one (a kill used to leave a truncated file that fails ``rerun rrd
    verify``), and a kill leaves only the temporary file, which the next run's
    output check removes (:func:`hybrid.io.remove_stale_temps`)."""

    def __init__(self, path: str | Path | None = None, *, spawn: bool = False,
                 application_id: str | None = None, recording_id: str | None = None,
                 task: Any = None) -> None:
        """``task`` (a :class:`hybrid.symbolic.Task`) names the skeletons' actions in the logs."""
        import rerun as rr

        self._rr = rr
        default_app, default_rec = run_ids(Path(path).stem if path else "run")
        self.application_id = application_id or default_app
        self.recording_id = recording_id or default_rec
        self.rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id)
        self.path = Path(path) if path else None
        self._ok = True
        self._candidates = 0
        self._best = -np.inf
        self._traced = False  # solver traces came per candidate (ObservedBackend)
        self._task = task
        self._tmp: Path | None = None
        if self.path is not None:
            import os

            from hybrid.io import temp_beside

            fd, self._tmp = temp_beside(self.path)
            os.close(fd)
            self.rec.save(str(self._tmp), default_blueprint=blueprint())
        elif spawn:
            self.rec.spawn(default_blueprint=blueprint())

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
                arch = rr.Boxes3D(half_sizes=[[s / 2 for s in obj.size]], colors=None if rgb is None else [rgb],
                                  fill_mode="solid", labels=[name])
            elif obj.shape == "sphere":
                arch = rr.Ellipsoids3D(half_sizes=[[obj.size[0]] * 3], colors=None if rgb is None else [rgb],
                                       fill_mode="solid", labels=[name])
            elif obj.shape in ("mesh", "bin", "cup"):  # the file's triangles; a container's floor and walls
                from hybrid.world.meshes import to_trimesh

                m = to_trimesh(obj, np.eye(4))
                arch = _mesh3d(rr, m.vertices, m.faces, rgb)
            else:
                r, h = obj.size[0], obj.size[1]
                arch = rr.Cylinders3D(lengths=[h], radii=[r], colors=None if rgb is None else [rgb],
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
                    arch = rr.Boxes3D(half_sizes=[[v / 2 for v in sh.size]], colors=[rgb], fill_mode="solid",
                                      labels=[j.name] if k == 0 else None)
                elif sh.shape == "sphere":
                    arch = rr.Ellipsoids3D(half_sizes=[[sh.size[0]] * 3], colors=[rgb], fill_mode="solid")
                elif sh.shape == "convex":  # a URDF link's hull, in its bounding box's frame
                    arch = _mesh3d(rr, sh.vertices, sh.faces, rgb)
                else:
                    arch = rr.Cylinders3D(lengths=[sh.size[1]], radii=[sh.size[0]], colors=[rgb],
                                          fill_mode="solid")
                self.rec.log(f"{ent}/geom", arch, static=True)
            if j.type == "planar" and not j.shapes:  # a mobile base without a shape: a disc to see it by
                r, h = BASE_VISUAL
                self.rec.log(f"world/robot/{j.name}/visual", rr.Transform3D(translation=[0, 0, h / 2]),
                             static=True)
                self.rec.log(f"world/robot/{j.name}/visual/geom", rr.Cylinders3D(
                    lengths=[h], radii=[r], colors=[[70, 70, 90]], fill_mode="solid",
                    labels=[f"{j.name} (visual only)"]), static=True)
            if robot is not None and j.name == robot.gripper:  # the approach direction (gripper z)
                self.rec.log(f"world/robot/{j.name}/approach", rr.Arrows3D(
                    origins=[[0, 0, -0.12]], vectors=[[0, 0, 0.1]], colors=[[230, 160, 30]]), static=True)
        initial = {n: np.r_[o.position, o.quaternion] for n, o in scene.objects.items()}
        home = _home_poses(robot) if robot is not None else {}
        for tl in TIMELINES:
            self._time(tl, 0)
            self._log_poses({**initial, **home})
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
    def __call__(self, event: SearchEvent) -> None:
        self._guard(self._on_event, event)

    def _names(self, skeleton: Sequence[int]) -> list[str]:
        return [self._task.action_name(a) for a in skeleton] if self._task is not None else []

    def _on_event(self, event: SearchEvent) -> None:
        rr = self._rr
        if isinstance(event, EndStateSolved):
            self._candidates += 1
            i = self._candidates
            self._time("search", i)
            result = event.result
            score = float(getattr(result, "score", np.nan))
            feasible = bool(getattr(result, "feasible", True))
            tag = "" if feasible else " [infeasible]"
            self.rec.log("search/candidates", rr.TextLog(
                f"#{i} score={score:.4g}{tag}: " + " ".join(self._names(event.skeleton)),
                level="INFO" if feasible else "WARN"))
            if np.isfinite(score):
                self.rec.log("search/score", rr.Scalars(score))
                if feasible and score > self._best:
                    self._best = score
            if np.isfinite(self._best):
                self.rec.log("search/best", rr.Scalars(self._best))
            poses = getattr(result, "poses", None)
            if poses:
                self._log_poses(poses)
        elif isinstance(event, Refined):  # a candidate after levels 2/3, with its outcome
            self._time("search", self._candidates)
            ok = event.outcome == "feasible"
            names = self._names(event.skeleton)
            why = f" ({event.status})" if event.status else ""
            self.rec.log("search/refined", rr.TextLog(
                f"candidate {event.index} score={float(event.score):.4g}: {event.outcome}{why}"
                + (": " + " ".join(names) if names else ""), level="INFO" if ok else "WARN"))
        elif isinstance(event, Pruned):
            self._time("search", self._candidates)
            names = self._names(event.skeleton)
            reason = f"{event.reason}: {' '.join(names)}" if names else event.reason
            self.rec.log("search/candidates", rr.TextLog(f"pruned: {reason}", level="WARN"))
        elif isinstance(event, LevelTrace):  # a level-2/3 solve of one candidate (ObservedBackend)
            self._traced = True
            self._log_trace(event.level, event.candidate, list(event.history))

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
        if not self._traced:  # no backend proxy saw the candidates: the chosen one's traces
            k = max(1, len(getattr(solution, "tried", None) or []))
            for level in ("keyframes", "path"):
                hist = getattr(getattr(solution, level, None), "history", None) or []
                self._log_trace(level, k, hist)
        plan = getattr(solution, "plan", None)
        if plan:
            self.rec.log("plan", rr.TextDocument("\n".join(plan)), static=True)

    def _log_trace(self, level: str, candidate: int, history: list[dict]) -> None:
        """Cost and violations per outer iteration of one candidate's solve, one
        series per metric: ``solver/<level>/candidate<k>/<metric>``."""
        rr = self._rr
        keys = ("sos", "max_eq", "max_ineq")
        if not history:
            return
        steps = np.arange(len(history))
        for key in keys:
            v = np.array([float(h.get(key, np.nan)) if h.get(key) is not None else np.nan for h in history])
            ok = np.isfinite(v)
            if ok.any():
                self.rec.send_columns(f"solver/{level}/candidate{candidate}/{key}",
                                      indexes=[rr.TimeColumn("solver", sequence=steps[ok])],
                                      columns=rr.Scalars.columns(scalars=v[ok]))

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


def _home_poses(robot: Any) -> dict[str, np.ndarray]:
    """``robot/<frame>`` -> pose (x y z qw qx qy qz) of every robot frame at home, by
    the general forward kinematics (the poses a path's slices carry)."""
    from hybrid.world.kinematics import World
    from hybrid.world.rotations import matrices_to_quats

    world = World.from_robot(robot, manipulation_frame=False)
    K = world.fk(np.asarray(robot.home(), float)[None, : world.n], jacobians=False)
    quats = matrices_to_quats(K.rot[0])
    return {f"robot/{n}": np.r_[K.pos[0, i], quats[i]] for i, n in enumerate(world.names)}


def read_back(path: str | Path) -> dict[str, set[str]]:
    """Entity path -> timelines it has data on (static data: ``'static'``); for tests."""
    from rerun.chunk import RrdReader

    out: dict[str, set[str]] = {}
    for chunk in RrdReader(str(path)).stream():
        ent = str(chunk.entity_path)
        tls = set(chunk.timeline_names) if not chunk.is_static else {"static"}
        out.setdefault(ent, set()).update(tls)
    return out


def _mesh3d(rr: Any, vertices: Any, faces: Any, rgb: list[int] | None) -> Any:
    """A triangle mesh archetype, one colour for every vertex."""
    V = np.asarray(vertices, np.float32)
    kw = {"vertex_colors": np.tile(np.asarray(rgb, np.uint8), (len(V), 1))} if rgb else {}
    return rr.Mesh3D(vertex_positions=V, triangle_indices=np.asarray(faces, np.uint32), **kw)
