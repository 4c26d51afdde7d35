"""Level 1: optimize the final configuration over the effective end space X*.

From a symbolic end state's kinematic structure and the scene geometry, the
objective builds psi as an NLP over the end-space variables (planar poses of
placed objects, heights from contact; see :mod:`hybrid.objectives.space`),
which a solver from :mod:`hybrid.komo` solves from a start point: a deterministic
*naive* layout (every object over its supporters' centroid, siblings on a grid over
their supporter), or the 2015 code's *random* one (uniform offsets of +-0.1 m and
random yaw), either optionally refined by the convex warm start
(:mod:`hybrid.lgp.warmstart`); coincident objects are pushed apart first.

The solver is the trust-region SQP (:mod:`hybrid.komo.sqp`) by default, the
augmented Lagrangian (``method='al'``) on request. Why the SQP: psi is dominated
by inequalities that are active at the optimum, which the SQP's QPs handle
directly (measured on random full rollouts: 4-5x fewer milliseconds at 20-30
objects, lower f where both are feasible). The convex warm start helps the AL
(it starts nearly feasible) but not the SQP, whose first QP already is that
step with yaw included, so it is on by default only for the AL.

Infeasible end states get ``score = -inf`` so no search ever prefers them: a
structural height mismatch (posts of different heights under one board) is
reported at once without optimizing, as are an end state the objective rejects
(``objective.admissible``, e.g. the cup in the gripper) and a structure the
objective proves infeasible from its index arrays (``objective.precheck``, e.g.
two posts that cannot both fit under a small board). A held object is not
part of X* (see :func:`hybrid.objectives.space.build_space`) and gets no pose.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid.komo.nlp import Tolerances
from hybrid.lgp.backend import EndStateResult
from hybrid.objectives.geometry import BOX, Geometry
from hybrid.objectives.space import EndSpace, build_space
from hybrid.symbolic.kinematics import KinematicStructure


@dataclass
class Level1Options:
    """Switches of level 1 (``warm_start`` on/off is the one the issue asks for)."""

    method: str = "sqp"  # 'sqp' (hybrid.komo.sqp, default) | 'al' (hybrid.komo.solver)
    warm_start: bool | None = None  # None: on for 'al' (it needs it), off for 'sqp' (no gain)
    start: str = "naive"  # 'naive' | 'random': the point the warm start (or the solver) starts from
    seed: int = 0  # for start='random'
    warm_iterations: int = 1
    warm_relax: float = 1e-3  # see hybrid.lgp.warmstart.warm_start
    tol: Tolerances = field(default_factory=Tolerances)
    precision: str = "fast"  # 'fast' | 'precise': see level1_solver_options
    solver_options: Any = None  # SolverOptions ('al') or SQPOptions ('sqp'); overrides precision


def level1_solver_options(precision: str = "fast", method: str = "al") -> Any:
    """Solver settings for level 1.

    ``method='sqp'``: :class:`hybrid.komo.sqp.SQPOptions`; ``'precise'`` tightens
    its stopping rules (no early stop once feasible and f settled). Measured with
    ``hybrid bench lgp-end`` on random full tower rollouts (same end states, quiet
    machine): median 10 / 23 ms at 20 / 30 objects against the AL's 53 / 112 ms, the
    same feasible fraction, f lower where both are feasible.

    ``method='al'``, the augmented Lagrangian:

    ``'fast'`` (default): search compares scores r - f whose r moves in steps of
    0.2 or more, so f needs ~1e-2, not 1e-9. The inner loop stops once an
    iteration gains less than 1e-5 relative (the default 1e-12 spends hundreds
    of Gauss-Newton steps creeping along flat valleys where a whole sub-tower
    slides at almost no cost), the outer loop at violations of 1e-4 (feasibility
    is judged at 1e-3), Levenberg-Marquardt gain-ratio steps take one evaluation
    per step, and the penalty starts at 100 (the warm start is nearly feasible).
    Measured on random full rollouts (10-100 objects): 2.5-4x faster than the
    solver's defaults, f above theirs by 0.004-0.011 on average.
    ``'precise'``: the solver's own defaults.

    Each method's module is imported only when asked for: importing the AL solver
    (scipy.linalg and the linear-solver cache) took ~0.13 s on the first call, which
    a profile over a few hundred end states showed as ~0.35 ms per SQP solve."""
    if precision not in ("fast", "precise"):
        raise ValueError(f"unknown level-1 precision '{precision}' (fast, precise)")
    if method == "sqp":
        from hybrid.komo.sqp import SQPOptions

        if precision == "precise":
            return SQPOptions(max_iterations=300, step_tol=1e-8, rel_decrease_tol=1e-12,
                              good_enough_violation=0.0)
        return SQPOptions()
    if method != "al":
        raise ValueError(f"unknown level-1 method '{method}' (sqp, al)")
    from hybrid.komo.solver import SolverOptions

    if precision == "precise":
        return SolverOptions()
    return SolverOptions(rel_decrease_tol=1e-5, step_control="lm", constraint_tol=1e-4, rho=100.0)


_ROT_JITTER = np.array([[math.cos(0.15), math.sin(0.15)], [-math.sin(0.15), math.cos(0.15)]])


def _grid(k: int, ax: float, ay: float) -> np.ndarray:
    """k cell centres of a near-square grid over the rectangle [-ax, ax] x [-ay, ay]
    (Python floats for the few cells: the same operations as on numpy arrays)."""
    ax, ay = max(ax, 1e-3), max(ay, 1e-3)
    nx = max(1, math.ceil(math.sqrt(k * ax / ay)))
    ny = math.ceil(k / nx)
    return np.array([(-ax + 2 * ax * ((i % nx) + 0.5) / nx, -ay + 2 * ay * ((i // nx) + 0.5) / ny)
                     for i in range(k)], float).reshape(k, 2)


def naive_start(space: EndSpace) -> np.ndarray:
    """Each placed object over its supporters' centroid; k > 1 objects on one
    supporter on a grid over the supporter's area shrunk by their size (in the
    supporter's frame), so they start apart and the warm start's linearized
    separations point where there is room; yaw 0.

    Objects are visited supporters first (a centroid uses the supporters' own
    start positions). The walk runs on Python floats, not numpy rows: per object
    it is a handful of scalar operations, where numpy's per-call overhead made it
    ~10 us per object (the same IEEE operations in the same order, so the same x0)."""
    n = space.n
    px, py = space.P0[:, 0].tolist(), space.P0[:, 1].tolist()
    yaw = np.where(space.col[:, 2] < 0, space.yaw0, 0.0).tolist()
    var = (space.col[:, 0] >= 0).tolist()
    sups = space.sup_index
    # siblings of an object on its first supporter f: the placed objects whose first
    # supporter is f, in index order (space.children() order)
    sibs: dict[int, list[int]] = {}
    for k in range(n):
        if var[k] and sups[k]:
            sibs.setdefault(sups[k][0], []).append(k)
    box = (space.code == BOX).tolist()
    half = space.half.tolist()
    hmax = space.half.max(axis=1).tolist()
    slots: dict[int, list[list[float]]] = {}
    for i in range(n):
        sup = sups[i]
        if not var[i] or not sup:
            continue
        if len(sup) == 1:
            px[i], py[i] = px[sup[0]], py[sup[0]]
        else:
            sx, sy = px[sup[0]], py[sup[0]]
            for s in sup[1:]:
                sx += px[s]
                sy += py[s]
            px[i], py[i] = sx / len(sup), sy / len(sup)
            if box[i]:  # diagonal along its first two posts
                dx, dy = px[sup[1]] - px[sup[0]], py[sup[1]] - py[sup[0]]
                r = hmax[sup[0]]
                ax, ay = max(half[i][0] - r, 1e-3), max(half[i][1] - r, 1e-3)
                yaw[i] = math.atan2(dy, dx) - math.atan2(ay, ax)
        f = sup[0]
        sib = sibs[f]
        if len(sib) > 1:
            if f not in slots:
                r = max([hmax[k] for k in sib])
                ax, ay = half[f][0] - r, half[f][1] - r
                loc = _grid(len(sib), 0.8 * ax, 0.8 * ay) @ _ROT_JITTER  # break symmetry
                c, s_ = math.cos(yaw[f]), math.sin(yaw[f])
                slots[f] = (np.array([px[f], py[f]]) + loc @ np.array([[c, s_], [-s_, c]])).tolist()
            if len(sup) == 1:
                px[i], py[i] = slots[f][sib.index(i)]
    P = space.P0.copy()
    P[:, 0], P[:, 1] = px, py
    return space.to_x(P, np.array(yaw, float))


def random_start(space: EndSpace, rng: np.random.Generator) -> np.ndarray:
    """The 2015 code's start: relative offsets uniform in +-0.1 m, yaw uniform."""
    P = space.P0.copy()
    yaw = space.yaw0.copy()
    var = set(space.variables)
    for x in space.names:
        if x not in var:
            continue
        i = space.index[x]
        sup = [space.index[s] for s in space.supports.get(x, ())]
        if sup:
            P[i, :2] = P[sup, :2].mean(axis=0) + rng.uniform(-0.1, 0.1, 2)
        if space.code[i] == BOX:
            yaw[i] = rng.uniform(-math.pi, math.pi)
    return space.to_x(P, yaw)


def untangle(nlp: Any, space: EndSpace, x: np.ndarray) -> np.ndarray:
    """``x`` with coincident separation pairs pushed apart (see
    :meth:`hybrid.objectives.terms.SeparationBlock.untangle`); other NLPs pass through."""
    blocks = [b for b in getattr(nlp, "blocks", ()) if hasattr(b, "untangle")]
    if not blocks or not space.n:
        return x
    P, yaw = space.pose_arrays(x)
    movable = space.col[:, 0] >= 0
    for b in blocks:
        P = b.untangle(P, movable)
    return space.to_x(P, yaw)


def yaw_quaternion(yaw: np.ndarray) -> np.ndarray:
    """(N, 4) wxyz quaternions of rotations about z."""
    h = 0.5 * np.asarray(yaw, float)
    q = np.zeros((h.size, 4))
    q[:, 0], q[:, 3] = np.cos(h), np.sin(h)
    return q


def _poses(space: EndSpace, geometry: Geometry, x: np.ndarray | None, held: str | None) -> dict:
    """7-vector (position, wxyz quaternion) of every scene object but the held one:
    the end space's objects at ``x``, the others where the geometry has them. One
    array operation for all objects (each value its own row of one array)."""
    names = [name for name in geometry if name != held]
    pos = [geometry[name].position for name in names]
    ang = [geometry[name].yaw for name in names]
    if x is not None and space.n:
        P, yaw = space.pose_arrays(x)
        Pl, yl = P.tolist(), yaw.tolist()
        index = space.index
        for k, name in enumerate(names):
            i = index.get(name)
            if i is not None:
                pos[k], ang[k] = Pl[i], yl[i]
    M = np.concatenate([np.array(pos, float).reshape(-1, 3), yaw_quaternion(np.array(ang, float))], axis=1)
    return dict(zip(names, M))


def solve_end_state(
    structure: KinematicStructure,
    geometry: Geometry,
    objective: Any,
    options: Level1Options | None = None,
    solver: Callable[..., Any] | None = None,
) -> EndStateResult:
    """Level 1 for one structure. ``solver(nlp, x0, tol=, options=)`` defaults
    to :func:`hybrid.komo.solver.solve`."""
    opt = options or Level1Options()
    t0 = time.perf_counter()
    admissible = getattr(objective, "admissible", None)
    why = admissible(structure, geometry) if admissible else None
    if why:
        return EndStateResult(feasible=False, cost=float("inf"), status=f"infeasible: {why}",
                              time_s=time.perf_counter() - t0)
    space = build_space(structure, geometry)
    reward = float(objective.reward(structure, space))
    if np.isnan(reward) or reward == float("inf"):
        return EndStateResult(feasible=False, cost=float("inf"), reward=reward,
                              status=f"numerical-fault: reward is {reward}",
                              time_s=time.perf_counter() - t0)
    if space.mismatch:
        return EndStateResult(
            feasible=False, cost=float("inf"), reward=reward,
            status="infeasible: height mismatch: " + "; ".join(space.mismatch),
            time_s=time.perf_counter() - t0, poses=_poses(space, geometry, None, structure.held),
        )
    pre = getattr(objective, "precheck", None)
    why = pre(space) if pre else None
    if why:
        return EndStateResult(
            feasible=False, cost=float("inf"), reward=reward, status=f"infeasible: packing: {why}",
            time_s=time.perf_counter() - t0, poses=_poses(space, geometry, None, structure.held),
        )
    nlp = objective.build(structure, geometry, space)
    if opt.start == "random":
        x0 = random_start(space, np.random.default_rng(opt.seed))
    elif opt.start == "naive":
        x0 = naive_start(space)
    else:
        raise ValueError(f"unknown level-1 start '{opt.start}' (naive, random)")
    terms: dict[str, float] = {}
    x0 = untangle(nlp, space, x0)
    warm = opt.warm_start if opt.warm_start is not None else opt.method == "al"
    if warm and nlp.dim:
        from hybrid.lgp.warmstart import warm_start

        ws = warm_start(nlp, x0, iterations=opt.warm_iterations, relax=opt.warm_relax)
        x0 = untangle(nlp, space, ws.x)
        terms["warm_qp_iterations"] = float(ws.iterations)
    if solver is None:
        if opt.method == "sqp":
            from hybrid.komo.sqp import solve_sqp as solver
        else:
            from hybrid.komo.solver import solve as solver
    if nlp.dim:
        sopt = (opt.solver_options if opt.solver_options is not None
                else level1_solver_options(opt.precision, opt.method))
        res = solver(nlp, x0, tol=opt.tol, options=sopt)
        x, feasible, status = res.x, bool(res.feasible), res.status
        f, max_eq, max_ineq = float(res.sos), float(res.max_eq), float(res.max_ineq)
        its, evals = int(res.iterations), int(res.evaluations)
    else:  # nothing placed: psi is a constant
        from hybrid.komo.nlp import violations

        x = x0
        phi, _ = nlp.evaluate(x)
        f, max_eq, max_ineq = violations(phi, nlp.types)
        feasible = max_eq <= opt.tol.eq and max_ineq <= opt.tol.ineq
        status, its, evals = "no variables", 0, 1
    terms.update(nlp.terms(x))
    return EndStateResult(
        feasible=feasible, cost=f, max_eq=max_eq, max_ineq=max_ineq,
        time_s=time.perf_counter() - t0, iterations=its, evaluations=evals,
        status=status if feasible else (f"infeasible: {status}" if not status.startswith("infeasible") else status),
        score=(reward - f) if feasible else float("-inf"), reward=reward,
        poses=_poses(space, geometry, x, structure.held), terms=terms,
    )
