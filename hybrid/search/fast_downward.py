"""``--search fast-downward``: hand a plain-PDDL problem to Fast Downward.

For users who want to compare or delegate: the problem goes to Fast Downward
through unified-planning (``up-fast-downward``'s ``fast-downward`` engine, a
satisficing configuration) where unified-planning can represent it, and
otherwise (derived predicates, which unified-planning 1.3 has no model of) to
the Fast Downward driver that package ships, run on the PDDL files
themselves. The plan comes back as our ground actions, so the result is a
normal :class:`SearchResult` (validated by ``hybrid plan`` like any other).
Problems with geometry are refused: Fast Downward knows nothing of level 1.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from hybrid.errors import InputError, PluginError
from hybrid.search.core import (
    STOP_EXHAUSTED,
    STOP_GOAL,
    STOP_TIME,
    SearchContext,
    SearchProblem,
    SearchResult,
)
from hybrid.search.strategy import Strategy
from hybrid.symbolic.task import Task


@dataclass
class FastDownwardOptions:
    via: str = field(default="auto", metadata={
        "help": "auto (unified-planning where it can represent the problem, else the driver), "
                "up, or driver"})
    alias: str = field(default="lama-first", metadata={
        "help": "driver: Fast Downward's --alias configuration"})

    def __post_init__(self) -> None:
        if self.via not in ("auto", "up", "driver"):
            raise InputError(f"via must be auto, up or driver, got {self.via!r}", field="via")


class FastDownward(Strategy[FastDownwardOptions]):
    name = "fast-downward"
    Options = FastDownwardOptions

    def search(self, problem: SearchProblem) -> SearchResult:
        ctx = SearchContext(problem, self.name)
        if not ctx.goal_terminal:
            raise InputError("search 'fast-downward' plans plain PDDL only (no scene, no "
                             "objective): Fast Downward has no geometry", field="search")
        task = ctx.task
        if not isinstance(task, Task):
            raise InputError("search 'fast-downward' needs a grounded PDDL task (hybrid.symbolic.load_task): "
                             "it hands the task's files to Fast Downward", field="search")
        limit = problem.limits.time_limit
        via = self.options.via
        if via == "auto":
            via = "driver" if "derived predicates" in getattr(task, "features", ()) else "up"
        names, reason = (self._via_up if via == "up" else self._via_driver)(task, limit)
        opts = self.options_dict() | {"via": via}
        if names is None:
            return ctx.result(reason, opts)
        node = ctx.root()
        for n in names:
            try:
                a = task.action_index(n)
            except KeyError as exc:
                raise PluginError(f"Fast Downward's plan has an action hybrid did not ground: "
                                  f"{n} ({exc.args[0]})") from None
            acts = node.actions
            if a not in acts:
                raise PluginError(f"Fast Downward's plan is not applicable in hybrid's task "
                                  f"at {n}")
            node = node.transition(acts.index(a), keep=False)
            ctx.expanded += 1
        if not node.is_candidate:
            raise PluginError("Fast Downward's plan does not reach the goal in hybrid's task")
        ctx.evaluate_node(node)
        return ctx.result(STOP_GOAL, opts)

    @staticmethod
    def _via_up(task: Task, limit: float | None) -> tuple[list[str] | None, str]:
        try:
            from unified_planning.engines import PlanGenerationResultStatus as S
            from unified_planning.shortcuts import OneshotPlanner
        except ImportError as exc:  # pragma: no cover - unified-planning is a dependency
            raise PluginError(f"search 'fast-downward' needs unified-planning: {exc}") from None
        task.up_problem.environment.credits_stream = None
        try:
            planner = OneshotPlanner(name="fast-downward")
        except Exception as exc:  # noqa: BLE001 - engine not installed: one clear message
            raise PluginError("search 'fast-downward' needs the up-fast-downward package "
                              f"(pip install up-fast-downward): {exc}") from None
        with planner:
            res = planner.solve(task.up_problem, timeout=limit)
        if res.status in (S.SOLVED_SATISFICING, S.SOLVED_OPTIMALLY) and res.plan is not None:
            return [("(" + " ".join([ai.action.name, *(str(p) for p in ai.actual_parameters)])
                     + ")") for ai in res.plan.actions], STOP_GOAL
        return None, STOP_TIME if res.status.name == "TIMEOUT" else STOP_EXHAUSTED

    def _via_driver(self, task: Task, limit: float | None) -> tuple[list[str] | None, str]:

        if fast_downward_driver() is None:
            raise PluginError("search 'fast-downward' needs the up-fast-downward package "
                              "(pip install up-fast-downward)")
        t0 = time.perf_counter()
        plan, _, _ = fast_downward(task.domain_path, task.problem_path,
                                   limit if limit is not None else 3600.0,
                                   alias=self.options.alias)
        if plan is None:
            timed_out = limit is not None and time.perf_counter() - t0 >= limit
            return None, STOP_TIME if timed_out else STOP_EXHAUSTED
        return plan, STOP_GOAL


def fast_downward_driver() -> Path | None:
    """The ``fast-downward.py`` driver that ``up-fast-downward`` ships, if installed."""
    try:
        import importlib.util

        spec = importlib.util.find_spec("up_fast_downward")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    for loc in spec.submodule_search_locations:
        p = Path(loc) / "downward" / "fast-downward.py"
        if p.is_file():
            return p
    return None


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the process group ``proc`` leads (the driver's translator and search)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()


_COST_RE = re.compile(r";\s*cost\s*=\s*([\d.]+)")


def fast_downward(domain: Path, problem: Path, time_limit: float, alias: str = "lama-first"
                  ) -> tuple[list[str] | None, float | None, float | None]:
    """(plan as action names, its cost, wall seconds) from Fast Downward's lama-first,
    or (None, None, seconds) when it finds none, (None, None, None) when absent."""
    driver = fast_downward_driver()
    if driver is None:
        return None, None, None
    with tempfile.TemporaryDirectory(prefix="hybrid-fd-") as tmp:
        plan_file = Path(tmp) / "plan"
        t0 = time.perf_counter()
        # the driver runs the translator and the search as child processes: give
        # it its own limit, and on our timeout kill its whole process group (a
        # killed driver alone leaves the search running, unlimited)
        proc = subprocess.Popen(
            [sys.executable, str(driver), "--overall-time-limit", f"{max(1, math.ceil(time_limit))}s",
             "--alias", alias, "--plan-file", str(plan_file), str(domain), str(problem)],
            cwd=tmp, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            proc.wait(timeout=time_limit + 5)
        except subprocess.TimeoutExpired:
            return None, None, time.perf_counter() - t0
        finally:  # also on Ctrl-C or an error in this process
            _kill_group(proc)
        dt = time.perf_counter() - t0
        if not plan_file.is_file():
            return None, None, dt
        lines = plan_file.read_text().splitlines()
    plan = [ln.strip() for ln in lines if ln.strip().startswith("(")]
    m = next((_COST_RE.search(ln) for ln in lines if _COST_RE.search(ln)), None)
    return plan, (float(m.group(1)) if m else float(len(plan))), dt
