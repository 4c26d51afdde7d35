"""The `robotic` peer of ``hybrid bench komo``: the same tower, built and solved by rai's C++ KOMO.

`robotic` (PyPI; Marc Toussaint's rai) is the method author's current KOMO, the bar issue 4
measures us against. It is optional (extra ``peer``): this module imports it only through
:func:`load_robotic`, which returns the reason instead of raising when it is absent.

The rai problem mirrors :func:`hybrid.bench._tower_scene.tower_task` (same tables, cube sizes,
start grid and tower poses, same phase layout: manipulation i grasps at phase 2i+1 and places
at phase 2i+2), with a *floating gripper* instead of our default robot (as the issue's rai
figures were measured): a free 6-DoF frame starting at the default robot's home hand position,
a collision-enabled palm box above its grasp centre. Kinematic switches are rai's own
``addModeSwitch(SY.stable)``: gripper -> cube over the carry phase, then previous cube (or the
target table) -> cube for the rest of the horizon, so the tower is a kinematic chain, as in
ours. Grasp: grasp centre == cube centre with aligned axes; place: cube at the tower pose,
upright. Collisions: ``FS.accumulatedCollisions`` == 0 (rai's idiom, FCL broadphase over all
contact shapes). Costs: squared velocities (keyframes, 1 slice per phase, order 1) or
accelerations (path, ``steps`` slices per phase, order 2); the path starts from rai's own
keyframes (``initWithWaypoints`` with interpolation), as ours starts from ours.

All rows are unscaled (meters, unit vectors), so rai's residuals are comparable with ours:
``max_eq``/``max_ineq`` are per-constraint maxima over the rows of rai's NLP at its solution,
judged by our strict tolerances; ``sum_eq``/``feasible`` are rai's own summed errors and
flag (its looser rule). rai's solver runs with its default options. Its solves are random;
repeat r is seeded with r + 1 (see :class:`PeerResult`).
"""

from __future__ import annotations

import atexit
import os
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from hybrid.bench._tower_scene import tower_task

INSTALL_HINT = "apt-get install liblapack3 && pip install robotic"
#: The default robot's home hand position (geometry/robots/default.yaml: 0.3 m above table
#: height, 0.4 m in front of the base at x = -0.1).
GRIPPER_HOME = (0.3, 0.0, 0.9)
PALM_OFFSET = 0.07  # palm centre above the grasp centre: its bottom clears a grasped cube by 1 cm
PALM_SIZE = (0.06, 0.06, 0.04)
EQ_TOL = INEQ_TOL = 1e-3  # our strict per-constraint rule (hybrid.komo.nlp.Tolerances defaults)


def load_robotic() -> tuple[ModuleType | None, str]:
    """Import `robotic`, or return ``(None, why)``.

    rai opens its log file ``z.log.global`` (and looks for ``rai.cfg``) in the current
    directory when the library loads, so the import runs with a private scratch directory
    as cwd: a benchmark run must not litter the user's directory. The cwd is restored at once.
    The directory is a fresh ``mkdtemp`` (mode 0700, removed at exit), not a fixed
    ``/tmp/hybrid-robotic``: any local user could create that one first and plant a
    ``rai.cfg`` in it for rai to read.
    """
    cwd = os.getcwd()
    try:
        scratch = tempfile.mkdtemp(prefix="hybrid-robotic-")
        atexit.register(shutil.rmtree, scratch, True)
        os.chdir(scratch)
        import robotic as ry
    except (ImportError, OSError, RuntimeError) as err:  # no liblapack3 -> ImportError
        return None, f"{type(err).__name__}: {err}".splitlines()[0]
    finally:
        os.chdir(cwd)
    return ry, ""


@dataclass
class PeerRun:
    """One seeded rai solve, measured at its solution."""

    seed: int
    time_s: float
    cpu_s: float
    evals: int
    max_eq: float  # per-constraint max |h| over rai's eq rows (unscaled: m / unit vectors)
    max_ineq: float  # per-constraint max g+ over its ineq rows (0 when it has none)
    sum_eq: float  # rai's own summed |h|
    sum_ineq: float
    feasible: bool  # rai's own flag

    @property
    def strict(self) -> bool:
        return self.max_eq <= EQ_TOL and self.max_ineq <= INEQ_TOL


@dataclass
class PeerResult:
    """``repeats`` rai solves of one problem, run ``r`` seeded with ``r + 1``.

    rai's solve is random (the same input gives different iterates unless ``ry.rnd_seed`` is
    set), so each repeat gets its own fixed seed: the benchmark is reproducible and still
    shows the spread (seeds start at 1: rai's seeds 0 and 1 give the same stream). Row
    values are medians over the runs; the flags are majorities, with the counts beside
    them. Frames and waypoints are from the first run (seed 1).
    """

    runs: list[PeerRun]
    dim: int
    rows: int
    placed: np.ndarray  # (N, 3): each cube's position at its place slice, read back from rai
    final: np.ndarray  # (N, 3): each cube's position at the last slice (it must stay placed)
    targets: np.ndarray  # (N, 3): the tower poses it should be at
    waypoints: list  # rai's per-slice configurations (keyframes initialize the path)

    def _median(self, key: str) -> float:
        return float(statistics.median(getattr(r, key) for r in self.runs))

    @property
    def time_s(self) -> float:
        return self._median("time_s")

    @property
    def cpu_s(self) -> float:
        return self._median("cpu_s")

    @property
    def evals(self) -> int:
        return round(self._median("evals"))

    @property
    def max_eq(self) -> float:
        return self._median("max_eq")

    @property
    def max_ineq(self) -> float:
        return self._median("max_ineq")

    @property
    def sum_eq(self) -> float:
        return self._median("sum_eq")

    @property
    def n_feasible(self) -> int:
        return sum(r.feasible for r in self.runs)

    @property
    def n_strict(self) -> int:
        return sum(r.strict for r in self.runs)

    @property
    def feasible(self) -> bool:
        return 2 * self.n_feasible > len(self.runs)

    @property
    def strict_feasible(self) -> bool:
        return 2 * self.n_strict > len(self.runs)


class RaiTower:
    """The N-cube tower as a rai KOMO problem (see the module docstring)."""

    def __init__(self, ry: ModuleType, n_objects: int) -> None:
        self.ry = ry
        self.n = n_objects
        self.bodies, self.ops = tower_task(n_objects)
        self.targets = np.array([op.p for op in self.ops], dtype=float)

    def config(self) -> Any:
        ry = self.ry
        C = ry.Config()
        C.addFrame("world")
        for b in self.bodies:
            C.addFrame(b.name).setShape(ry.ST.box, [float(s) for s in b.size]) \
                .setPosition([float(v) for v in b.p]).setContact(1)
        C.addFrame("gripper", "world").setJoint(ry.JT.free).setRelativePosition(list(GRIPPER_HOME)) \
            .setShape(ry.ST.marker, [0.05])
        C.addFrame("palm", "gripper").setRelativePosition([0.0, 0.0, PALM_OFFSET]) \
            .setShape(ry.ST.box, list(PALM_SIZE)).setContact(1)
        return C

    def komo(self, steps: int, order: int) -> Any:
        ry = self.ry
        C = self.config()
        k = ry.KOMO(C, 2.0 * self.n, steps, order, True)
        k.addControlObjective([], order, 1.0)
        k.addQuaternionNorms()
        k.addObjective([], ry.FS.accumulatedCollisions, [], ry.OT.eq, [1.0])
        for i, op in enumerate(self.ops):
            tg, tp = 2.0 * i + 1.0, 2.0 * i + 2.0
            support = op.place_support if isinstance(op.place_support, str) else op.place_support[0]
            k.addModeSwitch([tg, tp], ry.SY.stable, ["gripper", op.obj], True)
            k.addObjective([tg], ry.FS.positionDiff, ["gripper", op.obj], ry.OT.eq, [1.0])
            k.addObjective([tg], ry.FS.vectorZDiff, ["gripper", op.obj], ry.OT.eq, [1.0])
            k.addObjective([tg], ry.FS.vectorXDiff, ["gripper", op.obj], ry.OT.eq, [1.0])
            k.addModeSwitch([tp, -1.0], ry.SY.stable, [support, op.obj], False)
            k.addObjective([tp], ry.FS.position, [op.obj], ry.OT.eq, [1.0], [float(v) for v in op.p])
            k.addObjective([tp], ry.FS.vectorZ, [op.obj], ry.OT.eq, [1.0], [0.0, 0.0, 1.0])
            k.addObjective([tp], ry.FS.vectorX, [op.obj], ry.OT.eq, [1.0], [1.0, 0.0, 0.0])
        return k

    def solve(self, steps: int, order: int, repeats: int, waypoints: list | None = None) -> PeerResult:
        """Build afresh and solve ``repeats`` times (run r seeded with r + 1); only
        ``NLP_Solver.solve`` is timed."""
        ry = self.ry
        runs: list[PeerRun] = []
        for seed in range(1, repeats + 1):
            ry.rnd_seed(seed)
            k = self.komo(steps, order)
            if waypoints is not None:
                k.initWithWaypoints(waypoints, 1, True, 0.0, 0)
            nlp = k.nlp()
            solver = ry.NLP_Solver(nlp, verbose=0)
            t0, c0 = time.perf_counter(), time.process_time()
            ret = solver.solve()
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            phi, _ = nlp.evaluate(ret.x)
            types = np.array([int(t) for t in nlp.getTypes()])
            eq = np.abs(phi[types == int(ry.OT.eq)])
            ineq = phi[types == int(ry.OT.ineq)]
            runs.append(PeerRun(seed, wall, cpu, int(ret.evals), float(eq.max(initial=0.0)),
                                float(max(0.0, ineq.max(initial=0.0))), float(ret.eq), float(ret.ineq),
                                bool(ret.feasible)))
            if seed == 1:
                first = (k, int(nlp.getDimension()), int(phi.size))
        k, dim, rows = first
        placed = np.array([k.getFrame(op.obj, 2.0 * i + 2.0).getPosition() for i, op in enumerate(self.ops)])
        final = np.array([k.getFrame(op.obj, 2.0 * self.n).getPosition() for op in self.ops])
        return PeerResult(runs=runs, dim=dim, rows=rows, placed=placed, final=final,
                          targets=self.targets.copy(), waypoints=k.getPath_qAll())


PEER_KEYS = ("peer_time_s", "peer_cpu_s", "peer_evals", "peer_dim", "peer_eq", "peer_ineq",
             "peer_sum_eq", "peer_feasible", "peer_ok", "peer_strict", "ratio", "peer_status", "peer_runs")


def peer_columns(time_s: float | None, res: PeerResult | None, status: str | None) -> dict:
    """The peer fields of one bench row (all None when the peer did not run)."""
    row: dict = dict.fromkeys(PEER_KEYS)
    row["peer_status"] = status
    if res is not None:
        row.update(peer_time_s=res.time_s, peer_cpu_s=res.cpu_s, peer_evals=res.evals, peer_dim=res.dim,
                   peer_eq=res.max_eq, peer_ineq=res.max_ineq, peer_sum_eq=res.sum_eq,
                   peer_feasible=res.feasible, peer_ok=f"{res.n_feasible}/{len(res.runs)}",
                   peer_strict=res.strict_feasible,
                   peer_runs=[{"seed": r.seed, "time_s": r.time_s, "max_eq": r.max_eq, "max_ineq": r.max_ineq,
                               "sum_eq": r.sum_eq, "feasible": r.feasible} for r in res.runs],
                   ratio=(time_s / res.time_s) if (time_s is not None and res.time_s > 0) else None)
    return row
