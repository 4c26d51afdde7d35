"""Goal-directed delete-relaxation heuristics for best-first search on plain PDDL.

``h_add`` / ``h_max`` are the additive and max costs of the goal in the delete
relaxation (Bonet & Geffner); ``h_ff`` is the cost of a relaxed plan extracted
with h_add best supporters (as Fast Downward's "ff"). All are 0 at goal states
and ``inf`` when the goal is unreachable even ignoring deletes. Negative
preconditions and negative goal literals are ignored by the relaxation (so a
state that fails the goal only through a negative literal gets 0). ``h_max`` is
admissible; ``h_add`` and ``h_ff`` are not, but guide search far better.

The fixpoint is computed over whole arrays: each round evaluates every ground
action's precondition cost with one gather ``c[pre]`` and every atom's best
achiever with one ``minimum.reduceat`` over achievers sorted by atom, so the
Python work per call is one loop over the rounds (the relaxed depth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid.symbolic.task import State, Task

INF = float("inf")


@dataclass(frozen=True)
class _Relaxed:
    pre: np.ndarray  # (A, w) positive preconditions, padded with F
    cost: np.ndarray  # (A,)
    owners: np.ndarray  # achiever action of each (atom, action) add pair, sorted by atom
    starts: np.ndarray  # first pair of each achieved atom
    atoms: np.ndarray  # the achieved atoms (one per group)
    goal: np.ndarray  # positive goal atoms
    owner: np.ndarray  # real ground action of each relaxed action (-1: a derived rule)
    cols: tuple[np.ndarray, ...]  # pre's columns, contiguous


def _relaxed(task: Task) -> _Relaxed:
    r = task.cache.get("relaxed")
    if not isinstance(r, _Relaxed):
        g = task.grounding
        pre, cost, add_ptr, add_idx, real = task.relaxed_arrays()
        owner = np.repeat(np.arange(len(cost)), np.diff(add_ptr))
        order = np.argsort(add_idx, kind="stable")
        atoms_sorted = add_idx[order]
        starts = np.flatnonzero(np.r_[True, atoms_sorted[1:] != atoms_sorted[:-1]]) if len(order) else np.zeros(0, np.int64)
        r = _Relaxed(pre, cost, owner[order], starts, atoms_sorted[starts],
                     np.asarray(g.goal_pos, dtype=np.int64), real,
                     tuple(np.ascontiguousarray(pre[:, j]) for j in range(pre.shape[1])))
        task.cache["relaxed"] = r
    return r


def _fixpoint(task: Task, state: State, use_max: bool) -> tuple[np.ndarray, np.ndarray]:
    """Atom costs c (length F+2, pad slot F = 0) and action costs at the fixpoint.

    Full rounds over all actions (one gather each): an incremental version that
    recomputes only the actions whose preconditions changed was measured slower
    at these sizes (1.8x on a 40-block problem): the rounds are few."""
    R = _relaxed(task)
    F = task.num_atoms
    b = task.bits(state)
    c = np.full(F + 2, INF)
    c[: F + 1][b[: F + 1]] = 0.0
    c[F] = 0.0
    ac = np.zeros(0)
    cols = R.cols
    red = np.maximum if use_max else np.add
    for _ in range(F + 1):
        if not len(R.pre):
            break
        # one 1-D gather per precondition column (the (A, w) gather and its row
        # reduction cost twice as much at w <= 4); same order of additions
        ac = c[cols[0]]
        for col in cols[1:]:
            ac = red(ac, c[col])
        ac = ac + R.cost
        if not len(R.starts):
            break
        best = np.minimum.reduceat(ac[R.owners], R.starts)
        old = c[R.atoms]
        new = np.minimum(old, best)
        if np.array_equal(new, old):
            break
        c[R.atoms] = new
    return c, ac


def _formula(f, c: np.ndarray, use_max: bool) -> tuple[float, list[int]]:
    """Relaxed cost of a ground formula (ADL goal) and the atoms it needs: a negative
    literal is free, ``and`` sums (max), ``or`` takes its cheapest disjunct."""
    k = f[0]
    if k == "l":
        return (float(c[f[1]]), [f[1]]) if f[2] else (0.0, [])
    parts = [_formula(x, c, use_max) for x in f[1]]
    if k == "or":
        return min(parts, key=lambda t: t[0]) if parts else (INF, [])
    atoms = [a for _, at in parts for a in at]
    vals = [v for v, _ in parts]
    return (max(vals, default=0.0) if use_max else float(sum(vals))), atoms


def _goal_atoms(task: Task, c: np.ndarray, use_max: bool) -> np.ndarray:
    """The positive goal atoms, with an ADL goal's cheapest way to hold under ``c``."""
    goal = _relaxed(task).goal
    gf = task.grounding.goal_formula
    if gf is None:
        return goal
    v, atoms = _formula(gf, c, use_max)
    if not np.isfinite(v):
        return np.r_[goal, task.num_atoms + 1]  # slot F+1: cost inf (never reached)
    return np.unique(np.r_[goal, np.array(atoms, dtype=np.int64)])


def _trivial(task: Task, state: State) -> float | None:
    if not task.has_goal:
        return 0.0
    if task.grounding.goal_false:
        return INF
    if task.is_goal(state):
        return 0.0
    return None


def h_add(task: Task, state: State) -> float:
    """Additive delete-relaxation cost of the goal."""
    t = _trivial(task, state)
    if t is not None:
        return t
    c, _ = _fixpoint(task, state, use_max=False)
    return float(c[_goal_atoms(task, c, False)].sum())


def h_max(task: Task, state: State) -> float:
    """Max delete-relaxation cost of the goal (admissible)."""
    t = _trivial(task, state)
    if t is not None:
        return t
    c, _ = _fixpoint(task, state, use_max=True)
    goal = _goal_atoms(task, c, True)
    return float(c[goal].max()) if len(goal) else 0.0


def relaxed_plan(task: Task, state: State) -> list[int] | None:
    """A relaxed plan (ground action indices, supporters before their users) or None
    when the goal is relaxed-unreachable."""
    ids = _relaxed_plan(task, state)
    if ids is None:
        return None
    R = _relaxed(task)
    out: dict[int, None] = {}
    for x in ids:
        a = int(R.owner[x])
        if a >= 0:
            out.setdefault(a, None)
    return list(out)


def _relaxed_plan(task: Task, state: State) -> list[int] | None:
    """The relaxed plan over the relaxed actions (pseudo-actions included)."""
    R = _relaxed(task)
    c, ac = _fixpoint(task, state, use_max=False)
    return _relaxed_plan_from(task, R, c, ac)


def _relaxed_plan_from(task: Task, R: _Relaxed, c: np.ndarray,
                       ac: np.ndarray) -> list[int] | None:
    goal = _goal_atoms(task, c, False)
    if not np.isfinite(c[goal]).all():
        return None
    F = task.num_atoms
    vals = ac[R.owners]
    # best supporter of each achieved atom: the cheapest achiever (first index on ties)
    best = np.full(F + 2, -1, dtype=np.int64)
    if len(R.starts):
        # the first minimum of each atom's group: no sort, one reduceat
        mins = np.minimum.reduceat(vals, R.starts)
        sizes = np.diff(np.r_[R.starts, len(vals)])
        at_min = np.flatnonzero(vals == np.repeat(mins, sizes))
        best[R.atoms] = R.owners[at_min[np.searchsorted(at_min, R.starts)]]
    chosen: dict[int, None] = {}
    done: set[int] = set()

    def support(p: int) -> None:
        stack = [(p, False)]
        while stack:
            q, expanded = stack.pop()
            if expanded:
                chosen.setdefault(int(best[q]), None)
                continue
            if q in done or c[q] == 0.0:
                continue
            done.add(q)
            a = int(best[q])
            stack.append((q, True))
            stack.extend((int(x), False) for x in R.pre[a] if x < F and c[x] > 0.0)

    for p in goal.tolist():
        support(p)
    return list(chosen)


def h_ff(task: Task, state: State) -> float:
    """Cost of a relaxed plan with h_add best supporters (FF heuristic)."""
    t = _trivial(task, state)
    if t is not None:
        return t
    plan = _relaxed_plan(task, state)
    if plan is None:
        return INF
    return float(_relaxed(task).cost[plan].sum()) if plan else 0.0


def h_ff_helpful(task: Task, state: State) -> tuple[float, frozenset[int]]:
    """h_ff and the helpful actions (preferred operators): the relaxed plan's actions
    that are applicable in ``state`` (all their relaxed preconditions cost 0), as
    Fast Downward's ``ff`` heuristic marks them."""
    t = _trivial(task, state)
    if t is not None:
        return t, frozenset()
    R = _relaxed(task)
    c, ac = _fixpoint(task, state, use_max=False)
    ids = _relaxed_plan_from(task, R, c, ac)
    if ids is None:
        return INF, frozenset()
    if not ids:
        return 0.0, frozenset()
    arr = np.asarray(ids, dtype=np.int64)
    now = (c[R.pre[arr]] == 0.0).all(axis=1)
    owners = R.owner[arr[now]]
    return float(R.cost[arr].sum()), frozenset(int(a) for a in owners[owners >= 0])
