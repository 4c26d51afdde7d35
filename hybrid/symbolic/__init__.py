"""The symbolic layer: PDDL -> a grounded, fast STRIPS task with kinematic meaning.

Public API (others code against these names)::

    task = load_task("pddl/tower/domain.pddl", "pddl/tower/tower-3.pddl")
    s = task.init
    for a in task.applicable(s):
        print(task.action_name(a), task.action_cost(a))
    s2 = task.successor(s, task.action_index("(pick c1 side)"))
    task.kinematics(s2)            # KinematicStructure: supports, held, movable, fixed
    task.is_goal(s2), task.atoms(s2), task.holds(s2, "(holding c1)")

Reading goes through unified-planning's PDDLReader (kept as ``task.up_problem``
for plan validation); grounding is our own (``grounding.py``), done once.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from hybrid.errors import PDDLError
from hybrid.symbolic.extension import Extension
from hybrid.symbolic.kinematics import KinematicStructure
from hybrid.symbolic.task import Rollout, State, Task

__all__ = ["Extension", "KinematicStructure", "PDDLError", "Rollout", "State", "Task", "load_task"]


def load_task(domain: str | Path, problem: str | Path, warn: bool = True) -> Task:
    """Parse, validate the movable/support extension, and ground. PDDLError on bad input.

    Lenient inputs (``:types`` without ``:typing``, a type and an object sharing a
    name, names in two cases) are read; each gives one line in ``task.warnings``,
    also logged to the ``hybrid.pddl`` logger when ``warn`` (stderr by default)."""
    from hybrid.symbolic.extension import parse_extension, validate_extension
    from hybrid.symbolic.grounding import ground
    from hybrid.symbolic.reader import ReadInfo, make_reader, read_problem

    reader = make_reader()  # one-time set-up of unified-planning (seconds), not parse time
    t0 = time.perf_counter()
    info = ReadInfo()
    up_problem, dom, prob = read_problem(domain, problem, reader, info)
    ext = parse_extension(dom)
    arity = {f.name.lower(): f.arity for f in up_problem.fluents if f.type.is_bool_type()}
    types = {t.name.lower() for t in up_problem.user_types} | {"object"}
    validate_extension(ext, dom, arity, types)
    t1 = time.perf_counter()
    g = ground(up_problem, dom, prob, info.derived)
    task = Task(g, ext, up_problem, Path(domain), Path(problem))
    task.parse_time_s = t1 - t0
    task.ground_time_s = time.perf_counter() - t1  # grounding + the applicability index
    task.warnings = list(info.warnings)
    if warn:
        log = logging.getLogger("hybrid.pddl")
        for w in task.warnings:
            log.warning(w)
    return task
