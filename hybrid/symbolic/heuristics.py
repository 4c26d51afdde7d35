"""Goal-directed delete-relaxation heuristics for best-first search on plain PDDL.

``h_add`` / ``h_max`` are the additive and max costs of the goal in the delete
relaxation (Bonet & Geffner); ``h_ff`` is the cost of a relaxed plan extracted
with h_add best supporters (as Fast Downward's "ff"). All are 0 at goal states
and ``inf`` when the goal is unreachable even ignoring deletes. Negative
preconditions and negative goal literals are ignored by the relaxation (so a
state that fails the goal only through a negative literal gets 0). ``h_max`` is
admissible; ``h_add`` and ``h_ff`` are not, but guide search far better.

The fixpoint and the relaxed-plan closure are the two compiled kernels of
:mod:`hybrid.symbolic.relaxation` (a generalized Dijkstra, once per evaluated
state); this module builds their flat arrays once per task and does the rest
(ADL goal formulas, helpful actions, the ordered relaxed plan) with numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hybrid.symbolic import relaxation as kernels
from hybrid.symbolic.task import State, Task

INF = float("inf")


@dataclass(frozen=True)
class _Relaxed:
    """The delete relaxation as flat int64 arrays, built once per task (``task.cache``)."""

    pre: np.ndarray  # (A, w) positive preconditions, padded with F (F+1: never applicable)
    cost: np.ndarray  # (A,) float
    owners: np.ndarray  # achiever action of each (atom, action) add pair, sorted by atom
    starts: np.ndarray  # first pair of each achieved atom
    atoms: np.ndarray  # the achieved atoms (one per group)
    goal: np.ndarray  # positive goal atoms
    owner: np.ndarray  # real ground action of each relaxed action (-1: a derived rule)
    add_ptr: np.ndarray  # (A+1,) CSR of each action's add atoms
    add_idx: np.ndarray
    use_ptr: np.ndarray  # (F+2,) CSR atom -> actions with it as a precondition (row F: none)
    use_act: np.ndarray
    ach_ptr: np.ndarray  # (F+3,) CSR atom -> its achievers (= owners, grouped by atom)
    unsat: np.ndarray  # (A,) rows of use naming the action (F+1, never, counts: never 0)
    integral: bool  # every cost a whole number: the kernel may use its bucket queue
    goal_mask: np.ndarray  # (F+1,) the positive goal atoms, for the kernels' early stop
    goals: int  # distinct positive goal atoms; -1: no early stop (an ADL goal formula)


def _relaxed(task: Task, unit: bool = False) -> _Relaxed:
    """``unit``: every real action costs 1 (derived rules 0), as Fast Downward's
    lama-first evaluates h_ff (``cost_type=one``) on tasks with action costs."""
    if unit:
        cached = task.cache.get("relaxed_unit")
        if isinstance(cached, _Relaxed):
            return cached
        base = _relaxed(task)
        u = replace(base, cost=np.where(base.owner >= 0, 1.0, 0.0), integral=True)
        task.cache["relaxed_unit"] = u
        return u
    r = task.cache.get("relaxed")
    if not isinstance(r, _Relaxed):
        pre, cost, add_ptr, add_idx, real = task.relaxed_arrays()
        pre = np.ascontiguousarray(pre, dtype=np.int64)
        cost = np.ascontiguousarray(cost, dtype=np.float64)
        r = _build(task, pre, cost, np.asarray(add_ptr, dtype=np.int64),
                   np.asarray(add_idx, dtype=np.int64), np.asarray(real, dtype=np.int64),
                   np.ones(len(pre), dtype=bool))
        # relaxed reachability from the initial state (as Fast Downward's translator
        # prunes): an action unreachable even ignoring deletes is never applicable in
        # a reachable state, so it is left out of the kernels' indexes (woodworking:
        # 8k of 131k ground actions remain)
        c0, ac0 = _fixpoint(task, task.init, True, r, early=False)
        keep = np.isfinite(ac0)
        if not keep.all():
            r = _build(task, pre, cost, r.add_ptr, r.add_idx, r.owner, keep)
        task.prune_unreachable(np.isfinite(c0))  # the successor generator's index too
        task.cache["relaxed"] = r
    return r


def _build(task: Task, pre: np.ndarray, cost: np.ndarray, add_ptr: np.ndarray,
           add_idx: np.ndarray, real: np.ndarray, keep: np.ndarray) -> _Relaxed:
    """The kernels' arrays; actions outside ``keep`` stay in ``pre``/``cost`` (ids
    are the relaxed rows of ``task.relaxed_arrays()``) but in no index, so they
    are never evaluated (cost inf) and never supporters."""
    g = task.grounding
    F = task.num_atoms
    n_add = np.diff(add_ptr)
    owner = np.repeat(np.arange(len(cost)), n_add)
    kept_pair = np.repeat(keep, n_add)
    order = np.argsort(add_idx[kept_pair], kind="stable")
    atoms_sorted = add_idx[kept_pair][order]
    owners = owner[kept_pair][order]
    starts = np.flatnonzero(np.r_[True, atoms_sorted[1:] != atoms_sorted[:-1]]) \
        if len(order) else np.zeros(0, np.int64)
    # atom -> the actions using it, over F+1 rows: row F (the always-true pad)
    # lists the actions without preconditions, so the kernels start them by
    # popping F like any true atom
    free = (pre == F).all(axis=1) & keep
    flat = pre.ravel()
    use = (flat < F) & np.repeat(keep, pre.shape[1])
    use_a = np.r_[flat[use], np.full(int(free.sum()), F)]
    use_u = np.r_[np.repeat(np.arange(len(pre)), pre.shape[1])[use], np.flatnonzero(free)]
    uorder = np.argsort(use_a, kind="stable")
    goal = np.asarray(g.goal_pos, dtype=np.int64)
    return _Relaxed(
        pre, cost, owners.astype(np.int64), starts, atoms_sorted[starts],
        goal, real, add_ptr, add_idx,
        np.searchsorted(use_a[uorder], np.arange(F + 2)).astype(np.int64),
        use_u[uorder].astype(np.int64),
        np.searchsorted(atoms_sorted, np.arange(F + 3)).astype(np.int64),
        ((pre < F).sum(axis=1) + (pre == F + 1).sum(axis=1) + free).astype(np.int64),
        bool(np.all(cost == np.floor(cost)) and np.all(cost >= 0)),
        *_goal_stop(task, goal))


def _goal_stop(task: Task, goal: np.ndarray) -> tuple[np.ndarray, int]:
    """The kernels' early stop: the positive goal atoms, or none (-1) where an ADL
    goal formula reads atoms beyond them (its cheapest disjunct needs their costs)."""
    mask = np.zeros(task.num_atoms + 1, dtype=bool)
    mask[goal] = True
    return mask, (-1 if task.grounding.goal_formula is not None else int(mask.sum()))


def _fixpoint(task: Task, state: State, use_max: bool,
              R: _Relaxed | None = None, early: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Atom costs c (length F+2, pad slot F = 0) and action costs at the least
    fixpoint (compiled: :mod:`hybrid.symbolic.relaxation`; a bucket queue where
    the costs are whole numbers, a heap otherwise). ``early``: stop once the
    goal atoms and everything as cheap are final (the kernels' early stop):
    atoms dearer than the dearest goal then hold upper bounds only."""
    R = R if R is not None else _relaxed(task)
    args = (task.bits(state), R.pre, R.cost, R.unsat, R.use_ptr, R.use_act,
            R.add_ptr, R.add_idx, use_max, R.goal_mask, R.goals if early else -1)
    if R.integral:
        # buckets for values 0 .. n-1, n grown (and kept for the task) when a state
        # needs more; past _MAX_BUCKETS the heap is used
        got = task.cache.get("buckets")
        n = got if isinstance(got, int) else 256
        while n <= _MAX_BUCKETS:
            c, ac, ok = kernels.fixpoint(*args, n)
            if ok:
                return c, ac
            n *= 8
            task.cache["buckets"] = n
    c, ac, _ = kernels.fixpoint(*args, 0)
    return c, ac


# whole-number costs whose values reach this many buckets go to the heap
# (memory, and scanning the empty buckets)
_MAX_BUCKETS = 1 << 20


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
    walk), from the compiled closure (:func:`hybrid.symbolic.relaxation.relaxed_plan`).
    None when the goal is relaxed-unreachable."""
    goal = _goal_atoms(task, c, False)
    if not np.isfinite(c[goal]).all():
        return None
    return kernels.relaxed_plan(c, ac, np.ascontiguousarray(goal, dtype=np.int64), R.pre,
                                R.ach_ptr, R.owners)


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
