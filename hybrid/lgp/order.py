"""Build order: the same end state, placed bottom-up.

Why: search finds a *set* of placements; the order it happened to find them in
is arbitrary (a post may go onto a low board after a higher board of the tower
already overhangs that spot). A robot that grasps from above cannot descend
into the space under an overhang, so levels 2/3 then fail on an end state
that another order builds easily (seen: the 92.2 tower MCTS finds on
tower-12-s0 had no path as found, and has one bottom-up). Placing objects in
order of their final height leaves nothing above a placement when it is made.

Only plans that move each object once, as consecutive grasp-to-release runs
of actions, are reordered; the result is checked to be applicable and to reach
the same symbolic state, else the skeleton is returned unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hybrid.symbolic.task import Task


def bottom_up(task: Task, skeleton: Sequence[int], poses: Mapping[str, Any]) -> tuple[int, ...]:
    """``skeleton`` with its pick-and-place runs sorted by the final height of the
    object each run places (``poses[name][2]``; stable, so equal heights keep
    their order)."""
    skel = tuple(skeleton)
    runs = _runs(task, skel)
    if runs is None or len(runs) < 2:
        return skel
    if any(obj not in poses for obj, _ in runs):
        return skel
    order = sorted(range(len(runs)), key=lambda i: float(poses[runs[i][0]][2]))
    if order == list(range(len(runs))):
        return skel
    out = tuple(a for i in order for a in runs[i][1])
    return out if _same_end(task, skel, out) else skel


def _runs(task: Task, skel: tuple[int, ...]) -> list[tuple[str, tuple[int, ...]]] | None:
    """(object, its actions from grasp to release) per run, or None when the plan
    is not only such runs or moves an object twice."""
    s = task.init
    held = task.kinematics(s).held
    if held is not None:
        return None
    runs: list[tuple[str, tuple[int, ...]]] = []
    cur: list[int] = []
    obj: str | None = None
    for a in skel:
        s = task.successor(s, a)
        h = task.kinematics(s).held
        cur.append(a)
        if obj is None:
            if h is None:  # an action outside any grasp (e.g. a move of the robot)
                return None
            obj = h
        elif h != obj:
            if h is not None:  # a hand-over without a release
                return None
            runs.append((obj, tuple(cur)))
            cur, obj = [], None
    if cur or len({o for o, _ in runs}) != len(runs):
        return None
    return runs


def _same_end(task: Task, skel: tuple[int, ...], other: tuple[int, ...]) -> bool:
    def end(seq: tuple[int, ...]) -> Any:
        s = task.init
        for a in seq:
            if not task.is_applicable(s, a):
                return None
            s = task.successor(s, a)
        return s

    e = end(other)
    return e is not None and e == end(skel)
