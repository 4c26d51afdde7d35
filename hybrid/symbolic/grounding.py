"""A vectorized grounder for typed STRIPS read by unified-planning.

Why our own: unified-planning's grounder builds one Python object per ground
action and its simulator re-evaluates expressions at every step; the tower
domain at 100 objects has ~70 000 ground actions, most of them
``place-board-on-two-posts`` instances filtered by the static ``lt`` facts.

How: each schema is grounded by a join over its parameters, one parameter at a
time (numpy ``repeat``/``tile``), applying every static literal and (in)equality
as soon as its parameters are bound, so the ``B*P^2`` product is pruned to
``B*P^2/2`` on the fly. Atoms are encoded as mixed-radix int64 keys
(predicate, args...) so membership tests and the atom numbering are ``np.isin``
/ ``np.unique`` / ``searchsorted`` over whole arrays. Static predicates (no
action changes them) are evaluated here and never enter the state.

Supported: typed STRIPS, negative preconditions, equality, constants,
``:action-costs`` (``increase (total-cost)`` by a constant or a static
function of the parameters). Anything else raises a PDDLError naming the action.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid.errors import PDDLError
from hybrid.symbolic.reader import SourceText

# Rows of one schema's partial join before static filtering; beyond this the
# problem is too large to ground (memory) and the user gets a PDDLError instead.
MAX_JOIN_ROWS = 30_000_000

# An argument of a literal: ("p", parameter index) or ("c", object id)
Arg = tuple[str, int]


@dataclass(frozen=True)
class Lit:
    pred: int
    args: tuple[Arg, ...]
    positive: bool


@dataclass
class Schema:
    """One lifted action and, after grounding, its ground argument table."""

    name: str
    params: tuple[str, ...]
    param_types: tuple[str, ...]
    pre: list[Lit] = field(default_factory=list)  # fluent and static literals
    eqs: list[tuple[Arg, Arg, bool]] = field(default_factory=list)
    adds: list[Lit] = field(default_factory=list)
    dels: list[Lit] = field(default_factory=list)
    cost: list[Any] | None = None  # the increase (total-cost) FNodes, or None
    never: bool = False  # a precondition is the constant false
    args: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    # (K, arity) object ids, rows sorted lexicographically; keys: (K,) row keys for name -> index
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


@dataclass
class Grounding:
    """Everything the Task needs, as flat arrays over ground actions and atoms."""

    objects: list[str]
    obj_type: list[str]
    types: dict[str, str | None]
    preds: list[str]
    arity: list[int]
    static: list[bool]
    schemas: list[Schema]
    offsets: np.ndarray  # (S+1,) first ground action of each schema
    atom_keys: np.ndarray  # (F,) sorted atom keys: the atom numbering
    atom_pred: np.ndarray  # (F,)
    atom_args: np.ndarray  # (F, max arity), -1 padded
    pre_pos: np.ndarray  # (A, wp) atom ids, padded with F (a slot that is always true)
    pre_neg: np.ndarray  # (A, wn) atom ids, padded with F+1 (a slot that is always false)
    add_ptr: np.ndarray
    add_idx: np.ndarray
    del_ptr: np.ndarray
    del_idx: np.ndarray
    cost: np.ndarray  # (A,) float
    init: np.ndarray  # (F,) bool
    goal_pos: np.ndarray  # atom ids
    goal_neg: np.ndarray
    goal_false: bool  # a static goal literal is false: unreachable
    has_goal: bool
    static_keys: dict[int, np.ndarray]  # static pred -> sorted true keys
    radix: int
    max_arity: int
    has_costs: bool

    @property
    def num_atoms(self) -> int:
        return len(self.atom_keys)

    @property
    def num_actions(self) -> int:
        return int(self.offsets[-1])

    def key(self, pred: int, args) -> int:
        k = pred
        for a in args:
            k = k * self.radix + int(a)
        for _ in range(self.max_arity - len(args)):
            k = k * self.radix
        return k


class _Unsupported(Exception):
    pass


def ground(up_problem, dom: SourceText, prob: SourceText | None = None) -> Grounding:
    """Ground every action of a unified-planning Problem once."""
    pr = up_problem
    objs = list(pr.all_objects)
    names = [o.name for o in objs]
    oid = {n: i for i, n in enumerate(names)}
    n_obj = len(objs)
    types: dict[str, str | None] = {}
    for t in pr.user_types:
        types[t.name] = t.father.name if t.father is not None else None
    by_type: dict[str, list[int]] = {t: [] for t in types}
    by_type.setdefault("object", [])
    for i, o in enumerate(objs):
        t = o.type
        while t is not None:
            by_type.setdefault(t.name, []).append(i)
            t = t.father
        by_type["object"].append(i)
    dom_of = {t: np.array(sorted(set(v)), dtype=np.int64) for t, v in by_type.items()}

    bool_fl = [f for f in pr.fluents if f.type.is_bool_type()]
    num_fl = {f.name: f for f in pr.fluents if not f.type.is_bool_type()}
    pid = {f.name: i for i, f in enumerate(bool_fl)}
    preds = [f.name for f in bool_fl]
    arity = [f.arity for f in bool_fl]
    max_arity = max(arity + [0])
    radix = max(n_obj, 1)
    if (len(preds) + 1) * float(radix) ** max_arity >= 2.0**62:
        raise PDDLError(f"problem too large for the grounder: {n_obj} objects and predicates of "
                        f"arity {max_arity}", file=dom.path)

    def action_loc(name: str) -> tuple[int, int] | None:
        return dom.find(r"\(\s*:action\s+" + name.replace("-", r"\-") + r"(?![\w\-])")

    def arg_of(node, pidx: dict[str, int]) -> Arg:
        if node.is_parameter_exp():
            return ("p", pidx[node.parameter().name])
        if node.is_object_exp():
            return ("c", oid[node.object().name])
        raise _Unsupported(f"argument '{node}'")

    def literal(node, pidx, positive=True):
        if node.is_not():
            return literal(node.arg(0), pidx, not positive)
        if node.is_fluent_exp():
            f = node.fluent()
            if f.name not in pid:
                raise _Unsupported(f"numeric fluent '{f.name}' in a condition")
            return Lit(pid[f.name], tuple(arg_of(a, pidx) for a in node.args), positive)
        if node.is_equals():
            return (arg_of(node.arg(0), pidx), arg_of(node.arg(1), pidx), positive)
        if node.is_bool_constant():
            return bool(node.bool_constant_value()) == positive
        raise _Unsupported(f"condition '{node}' (only conjunctions of literals and equalities)")

    def conjunction(node, pidx):
        if node.is_and():
            for a in node.args:
                yield from conjunction(a, pidx)
        else:
            yield literal(node, pidx)

    # ---- schemas
    schemas: list[Schema] = []
    effect_preds: set[int] = set()
    cost_fluents: set[str] = set()
    for act in pr.actions:
        if not hasattr(act, "preconditions") or not hasattr(act, "effects"):
            raise PDDLError(f"action '{act.name}': only instantaneous actions are supported",
                            file=dom.path, line=(action_loc(act.name) or (None, None))[0])
        pidx = {p.name: i for i, p in enumerate(act.parameters)}
        sc = Schema(act.name, tuple(p.name for p in act.parameters),
                    tuple(p.type.name for p in act.parameters))
        try:
            for pre in act.preconditions:
                for lit in conjunction(pre, pidx):
                    if isinstance(lit, bool):
                        sc.never |= not lit
                    elif isinstance(lit, tuple):
                        sc.eqs.append(lit)
                    else:
                        sc.pre.append(lit)
            cost_terms = []
            for e in act.effects:
                if e.is_conditional() or e.is_forall():
                    raise _Unsupported("conditional or universal effects")
                fe = e.fluent
                if e.is_increase() and fe.fluent().name in num_fl and fe.fluent().arity == 0:
                    cost_fluents.add(fe.fluent().name)
                    cost_terms.append(e.value)
                    continue
                if not e.is_assignment() or fe.fluent().name not in pid:
                    raise _Unsupported(f"numeric effect on '{fe}'")
                lit = Lit(pid[fe.fluent().name], tuple(arg_of(a, pidx) for a in fe.args), True)
                effect_preds.add(lit.pred)
                if e.value.is_true():
                    sc.adds.append(lit)
                elif e.value.is_false():
                    sc.dels.append(lit)
                else:
                    raise _Unsupported(f"effect value '{e.value}'")
            sc.cost = cost_terms or None
        except _Unsupported as exc:
            loc = action_loc(act.name)
            raise PDDLError(f"action '{act.name}': unsupported {exc.args[0]}", file=dom.path,
                            line=loc[0] if loc else None, column=loc[1] if loc else None) from None
        except KeyError as exc:
            loc = action_loc(act.name)
            raise PDDLError(f"action '{act.name}': unknown name {exc}", file=dom.path,
                            line=loc[0] if loc else None) from None
        schemas.append(sc)
    for name in cost_fluents:
        if any(e.fluent.fluent().name == name and not e.is_increase()
               for a in pr.actions for e in a.effects):
            raise PDDLError(f"numeric fluent '{name}' is assigned, only increase is supported",
                            file=dom.path)
    static = [i not in effect_preds for i in range(len(preds))]

    # ---- initial state: true atoms of every predicate, numeric values of static functions
    pow_r = radix ** np.arange(max_arity, -1, -1, dtype=np.int64)  # weights for (pred, a0..)

    def key_py(p: int, args: tuple[int, ...]) -> int:
        k = p
        for a in args:
            k = k * radix + a
        return k * radix ** (max_arity - len(args))

    true_keys: dict[int, list[int]] = {i: [] for i in range(len(preds))}
    num_vals: dict[str, dict[tuple[int, ...], float]] = {n: {} for n in num_fl}
    for fexp, val in pr.explicit_initial_values.items():
        f = fexp.fluent()
        args = tuple(oid[a.object().name] for a in fexp.args)
        if f.name in pid:
            if val.is_true():
                true_keys[pid[f.name]].append(key_py(pid[f.name], args))
        else:
            num_vals[f.name][args] = float(val.constant_value())
    static_keys = {i: np.unique(np.array(true_keys[i], dtype=np.int64))
                   for i in range(len(preds)) if static[i]}

    def keys_for(lit: Lit, T: np.ndarray) -> np.ndarray:
        k = np.full(len(T), lit.pred * pow_r[0], dtype=np.int64)
        for j, (kind, v) in enumerate(lit.args):
            col = T[:, v] if kind == "p" else v
            k = k + col * pow_r[j + 1]
        return k

    def static_holds(lit: Lit, T: np.ndarray) -> np.ndarray:
        sk = static_keys[lit.pred]
        k = keys_for(lit, T)
        if len(sk) == 0:
            return np.zeros(len(T), dtype=bool)
        pos = np.searchsorted(sk, k)
        pos[pos == len(sk)] = 0
        return sk[pos] == k

    def max_param(args) -> int:
        return max((v for kind, v in args if kind == "p"), default=-1)

    # ---- the join, schema by schema
    for sc in schemas:
        ar = len(sc.params)
        pending: list[tuple[int, str, Any]] = []
        for lit in sc.pre:
            if static[lit.pred]:
                pending.append((max_param(lit.args), "s", lit))
        for a, b, pos in sc.eqs:
            pending.append((max(max_param([a]), max_param([b])), "e", (a, b, pos)))
        T = np.zeros((1, 0), dtype=np.int64)
        if sc.never:
            T = np.zeros((0, ar), dtype=np.int64)
        for j in range(-1, ar):
            if j >= 0:
                d = dom_of.get(sc.param_types[j])
                if d is None:
                    raise PDDLError(f"action '{sc.name}': unknown type '{sc.param_types[j]}'",
                                    file=dom.path)
                K = len(T)
                if K * len(d) > MAX_JOIN_ROWS:
                    loc = action_loc(sc.name)
                    raise PDDLError(
                        f"action '{sc.name}' has {K * len(d):,} candidate groundings after "
                        f"{j + 1} of its {ar} parameters (limit {MAX_JOIN_ROWS:,}); add static "
                        "preconditions or types that restrict its parameters",
                        file=dom.path, line=loc[0] if loc else None)
                T = np.hstack([np.repeat(T, len(d), axis=0), np.tile(d, K)[:, None]])
            for mp, kind, c in pending:
                if mp != j or len(T) == 0:
                    continue
                if kind == "s":
                    m = static_holds(c, T)
                    T = T[m if c.positive else ~m]
                else:
                    a, b, pos = c
                    va = T[:, a[1]] if a[0] == "p" else np.full(len(T), a[1])
                    vb = T[:, b[1]] if b[0] == "p" else np.full(len(T), b[1])
                    T = T[(va == vb) == pos]
        sc.args = T.reshape(len(T), ar)
        rk = np.zeros(len(T), dtype=np.int64)
        for j in range(ar):
            rk = rk * radix + sc.args[:, j]
        sc.keys = rk

    offsets = np.zeros(len(schemas) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(sc.args) for sc in schemas])
    A = int(offsets[-1])

    # ---- fluent atom keys of every ground action
    def lit_keys(sc: Schema, lits) -> list[np.ndarray]:
        return [keys_for(l, sc.args) for l in lits if not static[l.pred]]

    parts_pos, parts_neg, parts_add, parts_del = [], [], [], []
    for sc in schemas:
        parts_pos.append(lit_keys(sc, [l for l in sc.pre if l.positive]))
        parts_neg.append(lit_keys(sc, [l for l in sc.pre if not l.positive]))
        parts_add.append(lit_keys(sc, sc.adds))
        parts_del.append(lit_keys(sc, sc.dels))

    # goal
    goal_pos_k: list[int] = []
    goal_neg_k: list[int] = []
    goal_false, n_goal = False, 0
    try:
        for g in pr.goals:
            for lit in conjunction(g, {}):
                if isinstance(lit, bool):
                    goal_false |= not lit
                    n_goal += 0 if lit else 1
                    continue
                if isinstance(lit, tuple):
                    a, b, pos = lit
                    goal_false |= (a[1] == b[1]) != pos
                    n_goal += 1
                    continue
                n_goal += 1
                k = key_py(lit.pred, tuple(v for _, v in lit.args))
                if static[lit.pred]:
                    sk = static_keys[lit.pred]
                    held = bool(len(sk)) and bool(np.isin(k, sk))
                    goal_false |= held != lit.positive
                else:
                    (goal_pos_k if lit.positive else goal_neg_k).append(k)
    except _Unsupported as exc:
        loc = prob.find(r"\(\s*:goal\b") if prob is not None else None
        raise PDDLError(f"goal: unsupported {exc.args[0]}", file=prob.path if prob else None,
                        line=loc[0] if loc else None, column=loc[1] if loc else None) from None

    init_fl = [k for i in range(len(preds)) if not static[i] for k in true_keys[i]]
    allk = [np.array(init_fl, dtype=np.int64), np.array(goal_pos_k + goal_neg_k, dtype=np.int64)]
    for group in (parts_pos, parts_neg, parts_add, parts_del):
        for lst in group:
            allk.extend(lst)
    atom_keys = np.unique(np.concatenate(allk)) if allk else np.zeros(0, np.int64)
    F = len(atom_keys)

    def ids(k: np.ndarray) -> np.ndarray:
        return np.searchsorted(atom_keys, k)

    def padded(group, pad: int) -> np.ndarray:
        width = max((len(lst) for lst in group), default=0)
        out = np.full((A, max(width, 1)), pad, dtype=np.int64)
        for s, lst in enumerate(group):
            lo, hi = offsets[s], offsets[s + 1]
            for j, k in enumerate(lst):
                out[lo:hi, j] = ids(k)
        out.sort(axis=1)
        if out.shape[1] > 1:  # a repeated atom in one row (x = y) counts once
            dup = np.zeros(out.shape, dtype=bool)
            dup[:, 1:] = out[:, 1:] == out[:, :-1]
            out[dup] = pad
            out.sort(axis=1)
        return out

    def csr(group) -> tuple[np.ndarray, np.ndarray]:
        counts = np.zeros(A, dtype=np.int64)
        blocks = []
        for s, lst in enumerate(group):
            lo, hi = offsets[s], offsets[s + 1]
            if hi == lo:
                continue
            m = np.stack([ids(k) for k in lst], axis=1) if lst else np.zeros((hi - lo, 0), np.int64)
            m.sort(axis=1)
            # drop duplicate atoms within a row (e.g. (clear ?x) (clear ?y) with x = y)
            if m.shape[1] > 1:
                dup = np.zeros_like(m, dtype=bool)
                dup[:, 1:] = m[:, 1:] == m[:, :-1]
                counts[lo:hi] = (~dup).sum(axis=1)
                blocks.append(m[~dup])
            else:
                counts[lo:hi] = m.shape[1]
                blocks.append(m.ravel())
        ptr = np.zeros(A + 1, dtype=np.int64)
        ptr[1:] = np.cumsum(counts)
        idx = np.concatenate(blocks) if blocks else np.zeros(0, np.int64)
        return ptr, idx

    pre_pos = padded(parts_pos, F)
    pre_neg = padded(parts_neg, F + 1)
    add_ptr, add_idx = csr(parts_add)
    del_ptr, del_idx = csr(parts_del)

    # ---- costs
    has_costs = bool(cost_fluents)
    cost = np.ones(A, dtype=float) if not has_costs else np.zeros(A, dtype=float)
    if has_costs:
        for s, sc in enumerate(schemas):
            lo, hi = offsets[s], offsets[s + 1]
            if sc.cost is None or hi == lo:
                continue
            pidx = {p: i for i, p in enumerate(sc.params)}
            try:
                tot = np.zeros(hi - lo)
                for term in sc.cost:
                    tot = tot + _eval_num(term, sc.args, pidx, oid, num_vals)
            except _Unsupported as exc:
                loc = action_loc(sc.name)
                raise PDDLError(f"action '{sc.name}': unsupported cost {exc.args[0]}",
                                file=dom.path, line=loc[0] if loc else None) from None
            cost[lo:hi] = tot

    init = np.zeros(F, dtype=bool)
    if init_fl:
        init[ids(np.array(init_fl, dtype=np.int64))] = True
    atom_pred = atom_keys // pow_r[0]
    atom_args = np.full((F, max(max_arity, 1)), -1, dtype=np.int64)
    for j in range(max_arity):
        atom_args[:, j] = (atom_keys // pow_r[j + 1]) % radix
    ar_of = np.array(arity + [0], dtype=np.int64)[atom_pred] if F else np.zeros(0, np.int64)
    for j in range(max_arity):
        atom_args[ar_of <= j, j] = -1

    return Grounding(
        objects=names, obj_type=[o.type.name for o in objs], types=types, preds=preds,
        arity=arity, static=static, schemas=schemas, offsets=offsets, atom_keys=atom_keys,
        atom_pred=atom_pred, atom_args=atom_args, pre_pos=pre_pos, pre_neg=pre_neg,
        add_ptr=add_ptr, add_idx=add_idx, del_ptr=del_ptr, del_idx=del_idx, cost=cost,
        init=init, goal_pos=ids(np.array(goal_pos_k, dtype=np.int64)),
        goal_neg=ids(np.array(goal_neg_k, dtype=np.int64)), goal_false=goal_false,
        has_goal=n_goal > 0, static_keys=static_keys, radix=radix, max_arity=max_arity,
        has_costs=has_costs,
    )


def _eval_num(node, T: np.ndarray, pidx, oid, num_vals) -> np.ndarray:
    """A cost expression over the rows of a ground argument table."""
    K = len(T)
    if node.is_int_constant() or node.is_real_constant():
        return np.full(K, float(node.constant_value()))
    if node.is_plus():
        return sum((_eval_num(a, T, pidx, oid, num_vals) for a in node.args), np.zeros(K))
    if node.is_times():
        out = np.ones(K)
        for a in node.args:
            out = out * _eval_num(a, T, pidx, oid, num_vals)
        return out
    if node.is_minus():
        return _eval_num(node.arg(0), T, pidx, oid, num_vals) - _eval_num(node.arg(1), T, pidx, oid, num_vals)
    if node.is_fluent_exp() and node.fluent().name in num_vals:
        table = num_vals[node.fluent().name]
        cols = []
        for a in node.args:
            if a.is_parameter_exp():
                cols.append(T[:, pidx[a.parameter().name]])
            elif a.is_object_exp():
                cols.append(np.full(K, oid[a.object().name]))
            else:
                raise _Unsupported(f"'{node}'")
        out = np.empty(K)
        for r in range(K):
            tup = tuple(int(c[r]) for c in cols)
            if tup not in table:
                raise _Unsupported(f"'{node}': no initial value for some arguments")
            out[r] = table[tup]
        return out
    raise _Unsupported(f"'{node}'")
