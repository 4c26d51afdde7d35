"""The Python API: load a problem, plan, validate. The CLI is a thin layer over it.

::

    import hybrid
    problem = hybrid.load("pddl/tower/domain.pddl", "pddl/tower/tower-12-s0.pddl",
                          scene="geometry/tower-12-s0.yaml")
    solution = hybrid.plan(problem, search="mcts", seed=0, time_limit=30)
    print(solution.plan, solution.objective, solution.feasible)
    report = solution.to_json()

``plan`` runs the method's three levels (paper, section 4): search over
skeletons scored by level 1, then keyframes for the best candidates (pruning
those without feasible keyframes), then the full path for the best one whose
keyframes are feasible.

Budgets and interruption. ``time_limit`` bounds the whole of ``plan``: search
stops itself at its share, and (in the main thread, where POSIX interval timers
work) a timer cuts a level-2/3 solve still running at the limit. Ctrl-C
(KeyboardInterrupt) during search stops it with its best candidate so far;
during levels 2/3 it stops the level running. Either way the remaining levels
are *skipped*, the levels that finished are kept, and the returned Solution has
``stop_reason`` ``"interrupted"`` (or ``"time-limit"`` when the timer cut it)
with ``search["interrupted_in"]`` naming the stage; ``hybrid plan`` then writes
the report and exits 130. SIGTERM does the same under :class:`StopSignals`
(``hybrid plan`` and ``hybrid sweep`` install it; exit 143): it is raised as
:class:`Terminated`, a KeyboardInterrupt. A cut candidate is never called feasible.
Here ``time_limit`` counts from the call; ``hybrid plan --time-limit`` counts from
the process's start and passes what is left after loading.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hybrid.errors import InputError
from hybrid.report import LEVELS, Solution

if TYPE_CHECKING:
    from hybrid.lgp.backend import Backend
    from hybrid.objectives.base import Objective
    from hybrid.search.events import Observer, SearchEvent
    from hybrid.symbolic.task import Task
    from hybrid.world.scene import Scene

# Share of the time limit given to search when later levels also run: the rest is
# kept for keyframes and path so a time limit bounds the whole run.
SEARCH_SHARE = 0.6
# With a time limit and levels 2/3 to run, search stops once its best has not improved
# for max(PATIENCE_S, PATIENCE_SHARE * limit) seconds: measured on a 20-object tower,
# best-first found its best after 3.9 s and nothing better in the 50 s after it.
PATIENCE_S = 10.0
PATIENCE_SHARE = 0.15
# Level-1 evaluations a geometric search may spend when no time limit is given:
# best-first and beam would otherwise sweep the whole (huge) tower state space.
DEFAULT_MAX_EVALUATIONS = 2000


@dataclass
class Problem:
    """A loaded planning problem: the grounded task, its scene and objective (or None
    for plain PDDL), and where they came from."""

    task: Task
    scene: Scene | None = None
    objective: Objective | None = None
    objective_name: str | None = None
    domain: Path | None = None
    problem: Path | None = None
    scene_path: Path | None = None
    objective_options: dict[str, Any] = field(default_factory=dict)

    @property
    def geometric(self) -> bool:
        return self.scene is not None

    def backend(self) -> Backend:
        from hybrid.lgp.default import DefaultBackend, SymbolicBackend

        if self.scene is None:
            return SymbolicBackend(self.task)
        if self.objective is None:
            raise InputError("a problem with a scene needs an objective", field="objective")
        return DefaultBackend(self.task, self.scene, self.objective)


def load(domain: str | Path, problem: str | Path, scene: str | Path | None = None,
         objective: str | None = None, objective_options: Mapping[str, Any] | None = None,
         max_objects: int | None = None) -> Problem:
    """Parse and ground the PDDL, load and cross-check the scene, build the objective.

    The objective is ``objective``, else the domain's ``;; hybrid: objective NAME``
    declaration, else (:func:`hybrid.objectives.registry.default_objective`) the
    one every undeclared geometric domain gets; plain PDDL has none (its goal).
    A problem declaring more objects than ``max_objects`` (else ``HYBRID_MAX_OBJECTS``,
    else :data:`hybrid.io.MAX_OBJECTS`) is refused before it is parsed, as on the CLI.
    Raises :class:`hybrid.errors.InputError` (with file / line / field) on bad input.
    """
    from hybrid.io import check_problem_size
    from hybrid.objectives.registry import create, default_objective
    from hybrid.symbolic import load_task

    check_problem_size(problem, max_objects)
    task = load_task(domain, problem)
    sc = obj = None
    name = None
    if scene is not None:
        from hybrid.world import load_scene

        sc = load_scene(scene, task=task)
        from hybrid.motion.grasps import check_declared

        check_declared(sc)  # a declared grasp the robot's fingers can never make: refused before search
        name = objective or default_objective(_declared_objective(task, domain), geometric=True)
        if name is None:  # geometric=True always names one (UNDECLARED at worst)
            raise InputError("no objective for a scene", field="objective")
        obj = create(name, dict(objective_options or {}))
    elif objective is not None:
        raise InputError("an objective needs a scene (--scene FILE): plain PDDL has no geometry",
                         field="objective")
    return Problem(task=task, scene=sc, objective=obj, objective_name=name,
                   domain=Path(domain), problem=Path(problem),
                   scene_path=None if scene is None else Path(scene),
                   objective_options=dict(objective_options or {}))


def _declared_objective(task: Task, domain: str | Path) -> str | None:
    """The domain's declared objective, checked against the installed ones (a
    PluginError at the declaration's line when unknown)."""
    from hybrid.errors import PluginError
    from hybrid.plugins import objectives

    ext = task.extension
    name = ext.objective
    if name is None:
        return None
    try:
        objectives().entry(name)
    except PluginError as exc:
        raise PluginError(f"';; hybrid: objective {name}': {exc.message}", file=domain,
                          line=ext.lines.get(f"objective {name}")) from None
    return name


def _levels_upto(levels: str) -> tuple[str, ...]:
    if levels not in LEVELS:
        raise InputError(f"unknown level '{levels}'; expected one of {', '.join(LEVELS)}",
                         field="levels")
    return LEVELS[: LEVELS.index(levels) + 1]


def plan(problem: Problem, search: str | None = None,
         search_options: Sequence[str] | Mapping[str, Any] | None = None, *,
         seed: int = 0, time_limit: float | None = None, levels: str = "path",
         top_k: int = 5, observers: Sequence[Callable[[Any], None]] = (),
         backend: Backend | None = None, max_depth: int | None = None,
         max_evaluations: int | None = None, patience: float | None = None) -> Solution:
    """Search, then refine the best candidates level by level.

    ``search`` defaults to ``mcts`` with a scene, to ``best-first`` for plain PDDL, and
    to ``best-first`` with ``heuristic=ff`` for a scene whose problem has a goal the
    initial state does not already satisfy (a shelf to fill, blocks to sort: a goal
    search finds the short plan there, where MCTS on the objective wandered: 14
    actions on the 3-box shelf whose optimum is 6).
    ``time_limit`` bounds the whole run (search gets :data:`SEARCH_SHARE` of it when
    later levels run); without one, a geometric search stops after
    ``max_evaluations`` level-1 calls (default :data:`DEFAULT_MAX_EVALUATIONS`). The result is never *called* feasible unless every level run
    is feasible by its own strict tolerances. ``patience`` (seconds; 0: off) stops a
    search whose best has not improved for that long; by default it is on for
    geometric runs with a time limit and levels 2/3 (:data:`PATIENCE_S`), for the
    strategies that declare themselves ``patient`` (not beam).
    """
    from hybrid.lgp.backend import complete
    from hybrid.search import Limits, SearchProblem, make_strategy

    t0 = time.perf_counter()
    run_levels = _levels_upto(levels) if problem.geometric else ("end",)
    name = search or ("mcts" if problem.geometric else "best-first")
    if search is None and problem.geometric and _needs_goal(problem.task):
        name = "best-first"
        given = search_options or ()
        keys = set(given) if isinstance(given, Mapping) else {str(o).split("=", 1)[0].strip() for o in given}
        if "heuristic" not in keys:
            search_options = ({**given, "heuristic": "ff"} if isinstance(given, Mapping)
                              else [*given, "heuristic=ff"])
    strategy = make_strategy(name, search_options)
    be = complete(backend if backend is not None else problem.backend())
    search_time = None
    if time_limit is not None:
        if not time_limit > 0:
            raise InputError(f"time limit must be > 0 seconds, got {time_limit}", field="time-limit")
        search_time = time_limit * (SEARCH_SHARE if len(run_levels) > 1 else 0.95)
    if max_evaluations is None and time_limit is None and problem.geometric:
        max_evaluations = DEFAULT_MAX_EVALUATIONS
    if (patience is None and time_limit is not None and problem.geometric and len(run_levels) > 1
            and getattr(strategy, "patient", True)):
        patience = max(PATIENCE_S, PATIENCE_SHARE * time_limit)
    limits = Limits(seed=seed, time_limit=search_time, top_k=top_k, max_evaluations=max_evaluations,
                    patience=patience if patience else None,
                    **({"max_depth": max_depth} if max_depth is not None else {}))
    # the best candidate so far, for an interrupted search (plain PDDL has no partial result);
    # first in line, so an interrupt while a user's observer (a rerun logger) handles a
    # new best cannot lose it
    tracker = _BestSoFar() if problem.geometric else None
    sp = SearchProblem(task=problem.task, backend=be, limits=limits,
                       stop_at_goal=not problem.geometric,
                       observers=((tracker,) if tracker else ()) + tuple(observers))
    deadline = None if time_limit is None else t0 + time_limit
    cut: str | None = None  # why a stage was cut short ("interrupted" / "time-limit")
    try:
        with _hard_deadline(deadline):
            result = strategy.search(sp)
    except (KeyboardInterrupt, _TimeUp) as exc:
        cut = _cut_reason(exc)
        result = _partial_result(name, tracker, be, cut, t0)
    sol = Solution(plan=[], skeleton=[], levels_run=run_levels, seed=seed,
                   search=result.summary(), stop_reason=result.stop_reason)
    sol.search["backend"] = be.stats()
    if cut is not None:
        sol.search["interrupted_in"] = "search"
    st = _Progress()
    if cut is None:
        try:
            with _hard_deadline(deadline):
                _refine(result, run_levels, be, deadline, observers, sol, st)
        except (KeyboardInterrupt, _TimeUp) as exc:
            cut = _cut_reason(exc)
            if st.entry is not None:
                st.entry["pruned"] = f"{cut} during {st.stage}"
                sol.tried.append(st.entry)
            sol.stop_reason = cut
            sol.search["interrupted_in"] = st.stage
    chosen = st.chosen
    if chosen is None and result.candidates:
        chosen = (result.candidates[0], None, None)
    if (chosen is not None and problem.geometric and not chosen[0].skeleton
            and float(chosen[0].end.reward) <= 0.0):
        # The empty plan builds nothing (reward 0): with an objective on the final
        # geometry that is no solution, e.g. a tower problem where nothing can be stacked.
        sol.search["no_plan_reason"] = ("the only plan found is the empty one, which achieves "
                                        "nothing (reward 0)")
        chosen = None
    if chosen is not None:
        cand, kf, pth = chosen
        sol.skeleton = list(cand.skeleton)
        sol.plan = [problem.task.action_name(a) for a in cand.skeleton]
        sol.end, sol.keyframes, sol.path = cand.end, kf, pth
    sol.inputs = {
        "domain": str(problem.domain), "problem": str(problem.problem),
        "scene": None if problem.scene_path is None else str(problem.scene_path),
        "objective": problem.objective_name, "objective_options": problem.objective_options,
        "search": name, "search_options": strategy.options_dict(),
        "levels": levels, "time_limit": time_limit, "top_k": top_k,
        "max_evaluations": max_evaluations, "patience": patience or None,
    }
    sol.time_s = time.perf_counter() - t0
    return sol


def _needs_goal(task: Task) -> bool:
    """Whether the problem's goal must be achieved (it does not hold initially)."""
    return bool(getattr(task, "has_goal", False)) and not task.is_goal(task.init)


@dataclass
class _Progress:
    """Where levels 2/3 are: what an interrupt keeps."""

    chosen: Any = None  # (candidate, keyframes, path)
    stage: str = "keyframes"
    entry: dict[str, Any] | None = None  # the candidate being refined


def _refine(result: Any, run_levels: tuple[str, ...], be: Any, deadline: float | None,
            observers: Sequence[Callable[[Any], None]], sol: Solution, st: _Progress) -> None:
    """Levels 2/3 for the ranked candidates: ``st.chosen`` becomes the first that
    passes every level run, else the best partial one."""
    from hybrid.search.events import Refined

    refined = 0

    def tell(cand: Any, outcome: str, status: str) -> None:
        _emit(observers, Refined(tuple(cand.skeleton), float(cand.score), outcome, status, refined))

    for cand in result.candidates:
        if not cand.end.feasible:
            continue
        if deadline is not None and time.perf_counter() > deadline and st.chosen is not None:
            break
        entry: dict[str, Any] = {"plan_length": len(cand.skeleton), "score": cand.score}
        if "keyframes" in run_levels or "path" in run_levels:
            skel = tuple(be.build_order(cand.skeleton, cand.end))
            if skel != tuple(cand.skeleton):  # the same end state, built bottom-up
                cand = replace(cand, skeleton=skel)
                entry["reordered"] = True
        st.entry = entry
        refined += 1
        kf = pth = None
        if "keyframes" in run_levels:
            st.stage = "keyframes"
            kf = be.keyframes(cand.skeleton, cand.end)
            entry["keyframes"] = {"feasible": kf.feasible, "max_eq": kf.max_eq,
                                  "max_ineq": kf.max_ineq, "status": kf.status}
            if not kf.feasible:
                entry["pruned"] = "keyframes infeasible"
                tell(cand, "keyframes infeasible", kf.status)
                sol.tried.append(entry)
                st.entry = None
                if st.chosen is None:
                    st.chosen = (cand, kf, None)
                continue
            ch = st.chosen  # feasible keyframes beat infeasible ones; kept if a cut stops the path
            if ch is None or ch[1] is None or not ch[1].feasible:
                st.chosen = (cand, kf, None)
        if "path" in run_levels:
            st.stage = "path"
            pth = be.path(cand.skeleton, kf)
            entry["path"] = {"feasible": pth.feasible, "max_eq": pth.max_eq,
                             "max_ineq": pth.max_ineq, "status": pth.status}
            if not pth.feasible:
                entry["pruned"] = "path infeasible"
                tell(cand, "path infeasible", pth.status)
                sol.tried.append(entry)
                st.entry = None
                ch = st.chosen
                if ch is None or ch[1] is None or not ch[1].feasible or ch[0] is cand:
                    st.chosen = (cand, kf, pth)
                continue
        sol.tried.append(entry)
        tell(cand, "feasible", "")
        st.entry = None
        st.chosen = (cand, kf, pth)
        return


# ----------------------------------------------------------------------------- interruption


class _TimeUp(BaseException):
    """Raised by the interval timer at the time limit (a BaseException, like
    KeyboardInterrupt, so no ``except Exception`` inside a solver swallows it)."""


def _cut_reason(exc: BaseException) -> str:
    return "time-limit" if isinstance(exc, _TimeUp) else "interrupted"


@contextmanager
def _hard_deadline(deadline: float | None):
    """Raise :class:`_TimeUp` in this thread at ``deadline`` (perf_counter time).

    Only in the main thread of a POSIX process (signals); elsewhere the time
    limit stays the soft one the search and the candidate loop check."""
    if (deadline is None or not hasattr(signal, "setitimer")
            or threading.current_thread() is not threading.main_thread()):
        yield
        return

    active = [True]
    fired = [False]

    def _alarm(signum: int, frame: Any) -> None:
        if not active[0]:
            return
        fired[0] = True
        # again soon, should this one be swallowed: a signal handler's exception can land
        # in a destructor (seen: pyparsing's Forward.__del__), where Python only prints it
        signal.setitimer(signal.ITIMER_REAL, _REARM_S)
        raise _TimeUp()

    old = signal.signal(signal.SIGALRM, _alarm)
    try:
        signal.setitimer(signal.ITIMER_REAL, max(1e-3, deadline - time.perf_counter()))
        yield
    except Exception as exc:
        # Library code that catches BaseException turns our interrupt into an error of
        # its own (seen: trimesh wraps a failed submodule import, interrupted here, and
        # its next annotation raises TypeError): once the alarm has fired that is the
        # time limit, not a crash.
        if fired[0]:
            raise _TimeUp() from exc
        raise
    finally:
        active[0] = False  # (first: an alarm from here on is ignored)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


_REARM_S = 0.05  # s: the hard deadline's repeat while its exception has not got through


class Terminated(KeyboardInterrupt):
    """SIGTERM (what ``timeout``, systemd and batch schedulers send), raised where
    Ctrl-C raises KeyboardInterrupt. A subclass of it, so every place that keeps the
    best on Ctrl-C (search, levels 2/3, :func:`plan`) does the same on SIGTERM."""


class StopSignals:
    """SIGINT and SIGTERM for one command run, in two phases.

    While computing (``with stops.raising():``) SIGINT raises KeyboardInterrupt and
    SIGTERM :class:`Terminated`: search stops with its best, the remaining levels
    are skipped. While writing (``with stops.deferred():``) a signal is only
    recorded: the report was computed, and a second Ctrl-C (or the SIGTERM that
    follows a SIGINT) must not lose it half-written. ``first`` is the first signal
    received, ``exit_code`` the shell's convention for it (130, 143).

    Handlers are process state: installed on entry, the previous ones restored on
    exit; only in the main thread (elsewhere signals cannot be caught), and a SIGINT
    the parent set to be ignored (a background job) stays ignored."""

    def __init__(self) -> None:
        self.first: int | None = None
        self.received: list[int] = []

    @property
    def exit_code(self) -> int | None:
        return None if self.first is None else 128 + int(self.first)

    @property
    def name(self) -> str | None:
        return None if self.first is None else signal.Signals(self.first).name

    def _record(self, signum: int) -> None:
        self.received.append(signum)
        if self.first is None:
            self.first = signum

    def _raise(self, signum: int, frame: Any) -> None:
        self._record(signum)
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    def _defer(self, signum: int, frame: Any) -> None:
        self._record(signum)

    @contextmanager
    def _handlers(self, handler: Callable[[int, Any], None]):
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            prev = signal.getsignal(sig)
            if sig == signal.SIGINT and prev == signal.SIG_IGN:
                continue
            old[sig] = prev
            signal.signal(sig, handler)
        try:
            yield self
        finally:
            for sig, prev in old.items():
                signal.signal(sig, prev)

    def raising(self):
        """Signals interrupt (the computing phase)."""
        return self._handlers(self._raise)

    def deferred(self):
        """Signals wait (the writing phase)."""
        return self._handlers(self._defer)


def hard_deadline(deadline: float | None):
    """:func:`_hard_deadline` for callers outside this module (the CLI bounds
    loading with it); raises :class:`TimeUp` at ``deadline``."""
    return _hard_deadline(deadline)


TimeUp = _TimeUp


class _BestSoFar:
    """Observer keeping the best feasible skeleton a search has scored (its
    ``new-best`` events) and the counts, so an interrupted search keeps its best."""

    def __init__(self) -> None:
        self.best: tuple[int, ...] | None = None
        self.evaluated = 0
        self.expanded = 0

    def __call__(self, event: Any) -> None:
        kind = getattr(event, "kind", None)
        if kind == "new-best":
            self.best = tuple(event.skeleton)
        elif kind == "scored":
            self.evaluated = event.evaluation
        elif kind == "expanded":
            self.expanded = event.expansion


def _partial_result(name: str, tracker: _BestSoFar | None, be: Any, reason: str,
                    t0: float) -> Any:
    """A SearchResult for a search cut short: its best so far (level 1 is asked
    again for it; the default backend answers from its cache)."""
    from hybrid.search.core import Candidate, SearchResult

    cands = []
    if tracker is not None and tracker.best is not None:
        try:
            end = be.end_state(tracker.best)
            if end.feasible:
                cands.append(Candidate(tracker.best, end))
        except (KeyboardInterrupt, _TimeUp):  # a second Ctrl-C: give up the best
            pass
    best = cands[0] if cands else None
    return SearchResult(
        strategy=name, best_skeleton=None if best is None else best.skeleton,
        best=None if best is None else best.end, candidates=cands,
        expanded=0 if tracker is None else tracker.expanded,
        evaluated=0 if tracker is None else tracker.evaluated, cache_hits=0, generated=0,
        iterations=0, time_s=time.perf_counter() - t0, stop_reason=reason)


def _emit(observers: Sequence[Observer], event: SearchEvent) -> None:
    for ob in observers:
        ob(event)
