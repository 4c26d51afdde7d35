"""Level 1: optimize the final configuration over the effective end space X*.

From a symbolic end state's kinematic structure and the scene geometry, the
objective builds psi as an NLP over the end-space variables (planar poses of
placed objects, heights from contact; see :mod:`hybrid.lgp.level1.space`),
which :func:`hybrid.komo.solve` solves from a start point (:mod:`.starts`: a
deterministic *naive* layout, every object over its supporters' centroid and
siblings on a grid over their supporter, or the 2015 code's *random* one, uniform
offsets of +-0.1 m and random yaw), either optionally refined by the convex warm
start (:mod:`hybrid.lgp.level1.warmstart`); coincident objects are pushed apart first.

The front door picks the solver from the NLP: psi declares its constraints'
curvature, so it gets the trust-region SQP (:mod:`hybrid.komo.sqp`); an explicit
``Level1Options(algorithm=Algorithm.AL)`` asks for the augmented Lagrangian (for
comparisons). Why the SQP: psi is dominated by inequalities that are active at
the optimum, which the SQP's QPs handle directly (measured on random full
rollouts: 4-5x fewer milliseconds at 20-30 objects, lower f where both are
feasible). The convex warm start helps the AL (it starts nearly feasible) but not
the SQP, whose first QP already is that step with yaw included, so it is on by
default only when the AL runs.

Infeasible end states get ``score = -inf`` so no search ever prefers them: a
structural height mismatch (posts of different heights under one board) is
reported at once without optimizing, as are a structure the geometry refuses
(``EndSpace.refusals``: something in a cup that moves, an object too wide for a
container's floor; the status names which), an end state the objective rejects
(``objective.admissible``, e.g. the cup in the gripper) and a structure the
objective proves infeasible from its index arrays (``objective.precheck``, e.g.
two posts that cannot both fit under a small board). A held object is not
part of X* (see :func:`hybrid.lgp.level1.space.build_space`) and gets no pose.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hybrid.komo.front import Algorithm, SolveOptions, choose
from hybrid.komo.front import solve as komo_solve
from hybrid.komo.nlp import Tolerances
from hybrid.lgp.backend import EndStateResult
from hybrid.lgp.level1.geometry import Geometry
from hybrid.lgp.level1.space import EndSpace, build_space
from hybrid.lgp.level1.starts import naive_start, random_start, untangle
from hybrid.symbolic.kinematics import KinematicStructure

if TYPE_CHECKING:
    from hybrid.objectives.base import Objective


@dataclass
class Level1Options:
    """Switches of level 1 (``warm_start`` on/off is the one the issue asks for)."""

    algorithm: Algorithm | None = None  # None: the front door's choice (the SQP for psi); an
    # explicit one for comparisons (``hybrid bench lgp-end --method``)
    warm_start: bool | None = None  # None: on for the AL (it needs it), off for the SQP (no gain)
    start: str = "naive"  # 'naive' | 'random': the point the warm start (or the solver) starts from
    seed: int = 0  # for start='random'
    warm_iterations: int = 1
    warm_relax: float = 1e-3  # see hybrid.lgp.level1.warmstart.warm_start
    tol: Tolerances = field(default_factory=Tolerances)
    precision: str = "fast"  # 'fast' | 'precise': see level1_solver_options
    solver_options: SolveOptions | None = None  # a solver's settings here override precision's


def level1_solver_options(precision: str = "fast", algorithm: Algorithm = Algorithm.AL) -> Any:
    """Settings of ``algorithm`` for level 1.

    :attr:`Algorithm.SQP`: :class:`hybrid.komo.sqp.SQPOptions`; ``'precise'`` tightens
    its stopping rules (no early stop once feasible and f settled). Measured with
    ``hybrid bench lgp-end`` on random full tower rollouts (same end states, quiet
    machine): median 10 / 23 ms at 20 / 30 objects against the AL's 53 / 112 ms, the
    same feasible fraction, f lower where both are feasible.

    :attr:`Algorithm.AL`, the augmented Lagrangian (:class:`hybrid.komo.solver.SolverOptions`):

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

    Each solver's module is imported only when asked for: importing the AL solver
    (scipy.linalg and the linear-solver cache) took ~0.13 s on the first call, which
    a profile over a few hundred end states showed as ~0.35 ms per SQP solve."""
    if precision not in ("fast", "precise"):
        raise ValueError(f"unknown level-1 precision '{precision}' (fast, precise)")
    if algorithm is Algorithm.SQP:
        from hybrid.komo.sqp import SQPOptions

        if precision == "precise":
            return SQPOptions(max_iterations=300, step_tol=1e-8, rel_decrease_tol=1e-12,
                              good_enough_violation=0.0)
        return SQPOptions()
    if algorithm is not Algorithm.AL:
        raise ValueError(f"unknown level-1 algorithm {algorithm!r} (Algorithm.SQP, Algorithm.AL)")
    from hybrid.komo.solver import SolverOptions

    if precision == "precise":
        return SolverOptions()
    return SolverOptions(rel_decrease_tol=1e-5, step_control="lm", constraint_tol=1e-4, rho=100.0)


def _solve_options(opt: Level1Options, algorithm: Algorithm) -> SolveOptions:
    """The front door's options for level 1: ``opt.solver_options``' settings of the
    chosen solver, else the precision's preset for it (only that solver's module is
    imported), with the choice made explicit."""
    given = opt.solver_options
    mine = None if given is None else (given.sqp if algorithm is Algorithm.SQP else given.al)
    settings = mine if mine is not None else level1_solver_options(opt.precision, algorithm)
    if algorithm is Algorithm.SQP:
        from hybrid.komo.sqp import SQPOptions

        assert isinstance(settings, SQPOptions)
        return SolveOptions(sqp=settings, algorithm=algorithm)
    from hybrid.komo.solver import SolverOptions

    assert isinstance(settings, SolverOptions)
    return SolveOptions(al=settings, algorithm=algorithm)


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
    dz = [geometry[name].centre_dz for name in names]  # a bin's body is its floor: report the bin
    if any(dz):
        pos = [(p[0], p[1], p[2] + d) for p, d in zip(pos, dz)]
    M = np.concatenate([np.array(pos, float).reshape(-1, 3), yaw_quaternion(np.array(ang, float))], axis=1)
    return dict(zip(names, M))


def solve_end_state(
    structure: KinematicStructure,
    geometry: Geometry,
    objective: Objective,
    options: Level1Options | None = None,
    solver: Callable[..., Any] | None = None,
) -> EndStateResult:
    """Level 1 for one structure. ``solver(nlp, x0, tol=, options=)`` (given a
    :class:`~hybrid.komo.front.SolveOptions`) defaults to :func:`hybrid.komo.solve`."""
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
    if space.refusals:
        labels = dict.fromkeys(label for label, _ in space.refusals)
        return EndStateResult(
            feasible=False, cost=float("inf"), reward=reward,
            status="infeasible: " + "; ".join(
                f"{label}: " + "; ".join(why for lb, why in space.refusals if lb == label) for label in labels),
            time_s=time.perf_counter() - t0, poses=_poses(space, geometry, None, structure.held),
        )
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
    algorithm = choose(nlp, opt.algorithm)
    warm = opt.warm_start if opt.warm_start is not None else algorithm is Algorithm.AL
    if warm and nlp.dim:
        from hybrid.lgp.level1.warmstart import warm_start

        ws = warm_start(nlp, x0, iterations=opt.warm_iterations, relax=opt.warm_relax)
        x0 = untangle(nlp, space, ws.x)
        terms["warm_qp_iterations"] = float(ws.iterations)
    if nlp.dim:
        res = (solver or komo_solve)(nlp, x0, tol=opt.tol, options=_solve_options(opt, algorithm))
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
