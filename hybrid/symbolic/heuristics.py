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

import time
from dataclasses import dataclass, replace

import numpy as np

from hybrid.symbolic.task import State, Task

INF = float("inf")


@dataclass(frozen=True)
class _Relaxed:
    """The delete relaxation as flat int arrays, built once per task (``task.cache``)."""

    pre: np.ndarray  # (A, w) positive preconditions, padded with F (F+1: never applicable)
    cost: np.ndarray  # (A,)
    owners: np.ndarray  # achiever action of each (atom, action) add pair, sorted by atom
    starts: np.ndarray  # first pair of each achieved atom
    atoms: np.ndarray  # the achieved atoms (one per group)
    goal: np.ndarray  # positive goal atoms
    owner: np.ndarray  # real ground action of each relaxed action (-1: a derived rule)
    cols: tuple[np.ndarray, ...]  # pre's columns, contiguous
    add_ptr: np.ndarray  # (A+1,) CSR of each action's add atoms
    add_idx: np.ndarray
    use_ptr: np.ndarray  # (F+1,) CSR atom -> actions with it as a precondition
    use_act: np.ndarray
    ach_ptr: np.ndarray  # (F+3,) CSR atom -> its achievers (= owners, grouped by atom)
    adds: np.ndarray  # (A, k) add atoms per action, padded with F+2 (a scratch slot)
    free: np.ndarray  # actions without positive preconditions
    unsat: np.ndarray  # (A,) positive preconditions per action (F+1, never, counts)


def _relaxed(task: Task, unit: bool = False) -> _Relaxed:
    """``unit``: every real action costs 1 (derived rules 0), as Fast Downward's
    lama-first evaluates h_ff (``cost_type=one``) on tasks with action costs."""
    if unit:
        cached = task.cache.get("relaxed_unit")
        if isinstance(cached, _Relaxed):
            return cached
        base = _relaxed(task)
        u = replace(base, cost=np.where(base.owner >= 0, 1.0, 0.0))
        task.cache["relaxed_unit"] = u
        return u
    r = task.cache.get("relaxed")
    if not isinstance(r, _Relaxed):
        g = task.grounding
        F = task.num_atoms
        pre, cost, add_ptr, add_idx, real = task.relaxed_arrays()
        owner = np.repeat(np.arange(len(cost)), np.diff(add_ptr))
        order = np.argsort(add_idx, kind="stable")
        atoms_sorted = add_idx[order]
        starts = np.flatnonzero(np.r_[True, atoms_sorted[1:] != atoms_sorted[:-1]]) if len(order) else np.zeros(0, np.int64)
        flat = pre.ravel()
        users = np.repeat(np.arange(len(pre)), pre.shape[1])
        keep = flat < F
        uorder = np.argsort(flat[keep], kind="stable")
        use_atoms = flat[keep][uorder]
        r = _Relaxed(pre, cost, owner[order], starts, atoms_sorted[starts],
                     np.asarray(g.goal_pos, dtype=np.int64), real,
                     tuple(np.ascontiguousarray(pre[:, j]) for j in range(pre.shape[1])),
                     np.asarray(add_ptr, dtype=np.int64), np.asarray(add_idx, dtype=np.int64),
                     np.searchsorted(use_atoms, np.arange(F + 1)).astype(np.int64),
                     users[keep][uorder].astype(np.int64),
                     np.searchsorted(atoms_sorted, np.arange(F + 3)).astype(np.int64),
                     _padded_adds(add_ptr, add_idx, F + 2),
                     np.flatnonzero((pre == F).all(axis=1)),
                     (pre != F).sum(axis=1).astype(np.int64))
        task.cache["relaxed"] = r
    return r


def _padded_adds(ptr: np.ndarray, idx: np.ndarray, pad: int) -> np.ndarray:
    n = np.diff(ptr)
    out = np.full((len(n), max(int(n.max(initial=0)), 1)), pad, dtype=np.int64)
    rows = np.repeat(np.arange(len(n)), n)
    out[rows, np.arange(len(idx)) - np.repeat(ptr[:-1], n)] = idx
    return out


def _distinct(a: np.ndarray) -> np.ndarray:
    """Sorted distinct values: np.unique without its hashing path (several times
    slower on the few-hundred-element arrays of one layer, numpy 2.4)."""
    if len(a) < 2:
        return a
    a = np.sort(a)
    keep = np.empty(len(a), dtype=bool)
    keep[0] = True
    np.not_equal(a[1:], a[:-1], out=keep[1:])
    return a[keep]


def _ranges(ptr: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """Positions ``ptr[i] .. ptr[i+1]-1`` for every i in ``ids``, concatenated (no loop)."""
    lo = ptr[ids]
    n = ptr[ids + 1] - lo
    total = int(n.sum())
    if not total:
        return lo[:0]
    return np.repeat(lo - n.cumsum() + n, n) + np.arange(total)


# a frontier round that touches more than this share of the actions is done as a full round
_FULL_ROUND = 0.25


def _fixpoint(task: Task, state: State, use_max: bool,
              R: _Relaxed | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Atom costs c (length F+2, pad slot F = 0) and action costs at the fixpoint.

    Two ways to the same least fixpoint (identical values: the same additions
    in the same order): full rounds over all actions for small tasks, where
    numpy's per-call overhead dominates and a round is a handful of calls, and
    a sparse label-correcting sweep for large ones (see :func:`_sweep`)."""
    R = R if R is not None else _relaxed(task)
    way = task.cache.get("fixpoint")
    if way is None:
        way = task.cache["fixpoint"] = _calibrate(task, R)
    return (_sweep if way == "sweep" else _rounds)(task, R, state, use_max)


def _calibrate(task: Task, R: _Relaxed) -> str:
    """Which of the two is faster on this task, timed on the initial state: the
    answer depends on the task's shape (depth, fan-out), not just its size
    (the sweep is 2x faster on logistics, slower on transport), and both give
    the same values, so only speed depends on the choice."""
    best: dict[str, float] = {}
    for _ in range(3):
        for name, fn in (("rounds", _rounds), ("sweep", _sweep)):
            t = time.perf_counter()
            fn(task, R, task.init, False)
            best[name] = min(best.get(name, INF), time.perf_counter() - t)
    return min(best, key=lambda k: best[k])


def _rounds(task: Task, R: _Relaxed, state: State, use_max: bool) -> tuple[np.ndarray, np.ndarray]:
    """Full rounds: each evaluates every action's precondition cost with one gather
    per column and every atom's best achiever with one ``minimum.reduceat``."""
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
        ac = c[cols[0]]
        for col in cols[1:]:
            ac = red(ac, c[col])
        ac = ac + R.cost
        if not len(R.starts):
            break
        best = np.minimum.reduceat(ac[R.owners], R.starts)
        old = c[R.atoms]
        if not (best < old).any():  # cheaper than array_equal on the minimum
            break
        c[R.atoms] = np.minimum(old, best)
    return c, ac


def _sweep(task: Task, R: _Relaxed, state: State, use_max: bool) -> tuple[np.ndarray, np.ndarray]:
    """Label-correcting, counter-based: an action is evaluated once all its
    preconditions are reached (a count per action, lowered as atoms are first
    reached) and again only when one of them gets cheaper; its add atoms are
    lowered with ``minimum.at``. Each round touches the users of the atoms that
    changed in the round before, not every action: on deep, wide tasks
    (logistics, blocks, transport: 5-30k actions, 10-30 rounds) most actions
    are idle in most rounds."""
    F = task.num_atoms
    b = task.bits(state)
    c = np.full(F + 3, INF)  # slot F+2: where padded adds write, never read
    c[: F + 1][b[: F + 1]] = 0.0
    c[F] = 0.0
    A = len(R.pre)
    ac = np.full(A, INF)
    if not A:
        return c[: F + 2], ac
    cols = R.cols
    red = np.maximum if use_max else np.add
    limit = _FULL_ROUND * A
    changed = np.flatnonzero(b[:F])
    newly = changed
    reached = np.zeros(F + 3, dtype=bool)
    reached[changed] = True
    unsat = R.unsat.copy()  # preconditions not reached yet, per action
    mark = np.zeros(F + 3, dtype=bool)
    first = True
    for _ in range(F + 2):
        if len(newly):
            np.subtract.at(unsat, R.use_act[_ranges(R.use_ptr, newly)], 1)
        # the actions that use a changed atom (first: a true one, or none at all) and
        # have all their preconditions reached; repeats are kept (np.unique sorts:
        # dearer than evaluating twice the few actions two changed atoms share)
        acts = R.use_act[_ranges(R.use_ptr, changed)]
        if first:
            acts = np.concatenate([acts, R.free])
            first = False
        acts = acts[unsat[acts] == 0]
        if not len(acts):
            break
        if len(acts) > limit:  # most of the task: a full round is cheaper
            ac = c[cols[0]]
            for col in cols[1:]:
                ac = red(ac, c[col])
            ac = ac + R.cost
            best = np.minimum.reduceat(ac[R.owners], R.starts)
            old = c[R.atoms]
            lower = best < old
            changed = R.atoms[lower]
            c[changed] = best[lower]
        else:
            v = c[cols[0][acts]]
            for col in cols[1:]:
                v = red(v, c[col[acts]])
            v = v + R.cost[acts]
            ac[acts] = v
            tgt = R.adds[acts].ravel()
            val = np.repeat(v, R.adds.shape[1])
            lower = val < c[tgt]
            if not lower.any():
                break
            tgt = tgt[lower]
            np.minimum.at(c, tgt, val[lower])
            mark[tgt] = True
            mark[F + 2] = False
            changed = np.flatnonzero(mark)
            mark[changed] = False
        if not len(changed):
            break
        newly = changed[~reached[changed]]
        reached[newly] = True
    return c[: F + 2], ac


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
    best = _supporters(R, ac, F)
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


def _supporters(R: _Relaxed, ac: np.ndarray, F: int) -> np.ndarray:
    """Each atom's best supporter: its cheapest achiever, the first on ties (-1: none)."""
    best = np.full(F + 2, -1, dtype=np.int64)
    if len(R.starts):
        vals = ac[R.owners]
        mins = np.minimum.reduceat(vals, R.starts)
        sizes = np.diff(np.r_[R.starts, len(vals)])
        at_min = np.flatnonzero(vals == np.repeat(mins, sizes))
        best[R.atoms] = R.owners[at_min[np.searchsorted(at_min, R.starts)]]
    return best


def _chosen(task: Task, R: _Relaxed, c: np.ndarray, ac: np.ndarray) -> np.ndarray | None:
    """The relaxed plan's actions (sorted ids; the same set as :func:`relaxed_plan`'s
    walk), extracted a layer at a time: the open atoms' best supporters, then
    those supporters' preconditions of cost > 0 not yet opened. None when the
    goal is relaxed-unreachable."""
    goal = _goal_atoms(task, c, False)
    if not np.isfinite(c[goal]).all():
        return None
    F = task.num_atoms
    best = _supporters(R, ac, F)
    front = _distinct(goal[c[goal] > 0.0])
    opened = np.zeros(F + 2, dtype=bool)
    chosen = np.zeros(len(R.pre), dtype=bool)
    while len(front):
        opened[front] = True
        sup = best[front]
        sup = sup[~chosen[sup]]
        if not len(sup):
            break
        chosen[sup] = True
        p = R.pre[sup].ravel()
        p = p[(c[p] > 0.0) & ~opened[p]]  # the padding F costs 0
        front = _distinct(p)
    return np.flatnonzero(chosen)


def h_ff(task: Task, state: State, unit: bool = False) -> float:
    """Cost of a relaxed plan with h_add best supporters (FF heuristic); ``unit``:
    with every action costing 1 (its length)."""
    t = _trivial(task, state)
    if t is not None:
        return t
    R = _relaxed(task, unit)
    c, ac = _fixpoint(task, state, False, R)
    ids = _chosen(task, R, c, ac)
    if ids is None:
        return INF
    return float(R.cost[ids].sum()) if len(ids) else 0.0


def h_ff_helpful(task: Task, state: State, unit: bool = False) -> tuple[float, frozenset[int]]:
    """h_ff and the helpful actions (preferred operators): the relaxed plan's actions
    that are applicable in ``state`` (all their relaxed preconditions cost 0), as
    Fast Downward's ``ff`` heuristic marks them."""
    t = _trivial(task, state)
    if t is not None:
        return t, frozenset()
    R = _relaxed(task, unit)
    c, ac = _fixpoint(task, state, False, R)
    arr = _chosen(task, R, c, ac)
    if arr is None:
        return INF, frozenset()
    if not len(arr):
        return 0.0, frozenset()
    now = (c[R.pre[arr]] == 0.0).all(axis=1)
    owners = R.owner[arr[now]]
    return float(R.cost[arr].sum()), frozenset(owners[owners >= 0].tolist())
