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

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybrid.errors import PDDLError
from hybrid.symbolic.adl import (
    FromSExpr,
    FromUP,
    Instantiator,
    Unsupported,
    conjuncts,
    dnf,
    is_literal,
    keys_in,
    preds_in,
    split_literals,
    to_ids,
)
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
    complex: list[Any] = field(default_factory=list)  # ADL precondition parts (lifted formulas)
    ceffs: list[Any] = field(default_factory=list)  # (forall vars, condition, Lit, is_add)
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
    # ADL and derived predicates (empty for STRIPS: the bitset fast path alone)
    pre_formula: dict[int, Any] = field(default_factory=dict)  # action -> residual condition
    cond_effects: dict[int, list[Any]] = field(default_factory=dict)  # action -> [CondEffect]
    goal_formula: Any = None  # residual goal condition (atom ids) or None
    derived: list[Any] = field(default_factory=list)  # strata of DerivedLayer, lowest first
    derived_atoms: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    is_derived: list[bool] = field(default_factory=list)  # per predicate
    features: tuple[str, ...] = ()  # what beyond STRIPS the task uses, for reports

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


@dataclass
class CondEffect:
    """One conditional effect of a ground action: when the condition holds in the state
    the action is applied in, ``add``/``dele`` apply too (atom ids)."""

    pos: np.ndarray
    neg: np.ndarray
    rest: Any  # residual ground formula (atom ids) or None
    add: np.ndarray
    dele: np.ndarray


@dataclass
class DerivedLayer:
    """The ground rules of one stratum: head <- all(pos) and none(neg) [and rest]."""

    head: np.ndarray  # (R,)
    pos: np.ndarray  # (R, wp) padded with F (always true)
    neg: np.ndarray  # (R, wn) padded with F+1 (always false)
    other: list[tuple[int, Any]]  # (head id, ground formula) for rules kept as formulas


_Unsupported = Unsupported


@dataclass
class _Universe:
    """Objects, types and predicates of one problem, and the atom-key encoding over them."""

    names: list[str]
    oid: dict[str, int]
    obj_type: list[str]
    types: dict[str, str | None]
    dom_of: dict[str, np.ndarray]  # type -> sorted object ids (subtypes included)
    pid: dict[str, int]
    preds: list[str]
    arity: list[int]
    num_fl: dict[str, Any]  # numeric fluents by name
    max_arity: int
    radix: int
    pow_r: np.ndarray  # weights of (pred, a0, a1, ...) in a key

    def key_py(self, p: int, args: tuple[int, ...]) -> int:
        k = p
        for a in args:
            k = k * self.radix + a
        return k * self.radix ** (self.max_arity - len(args))


def _universe(pr, dom: SourceText) -> _Universe:
    """Step 1: number objects and predicates; each type's objects; the key radix."""
    objs = list(pr.all_objects)
    names = [o.name for o in objs]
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
    arity = [f.arity for f in bool_fl]
    max_arity = max(arity + [0])
    radix = max(len(objs), 1)
    preds = [f.name for f in bool_fl]
    if (len(preds) + 1) * float(radix) ** max_arity >= 2.0**62:
        raise PDDLError(f"problem too large for the grounder: {len(objs)} objects and predicates "
                        f"of arity {max_arity}", file=dom.path)
    return _Universe(
        names=names, oid={n: i for i, n in enumerate(names)}, obj_type=[o.type.name for o in objs],
        types=types, dom_of=dom_of, pid={f.name: i for i, f in enumerate(bool_fl)}, preds=preds,
        arity=arity, num_fl={f.name: f for f in pr.fluents if not f.type.is_bool_type()},
        max_arity=max_arity, radix=radix,
        pow_r=radix ** np.arange(max_arity, -1, -1, dtype=np.int64))


def _lit_of(f) -> Any:
    """A literal lifted formula as the join's Lit / eq tuple / bool."""
    if f[0] == "lit":
        return Lit(f[1], f[2], f[3])
    if f[0] == "eq":
        return (f[1], f[2], f[3])
    return f[0] == "T"


def _action_loc(dom: SourceText, name: str) -> tuple[int, int] | None:
    return dom.find(r"\(\s*:action\s+" + re.escape(name) + r"(?![\w\-])")


def _metric_costs(pr, prob: SourceText | None) -> dict[str, Any] | None:
    """Step 2: per-action costs from the metric (unified-planning moved them there
    from the effects); None without a cost metric."""
    metric_costs: dict[str, Any] | None = None
    for qm in pr.quality_metrics:
        if qm.is_minimize_action_costs():
            metric_costs = {a.name: c for a, c in qm.costs.items()}
            if qm.default is not None and not (qm.default.is_int_constant()
                                               and qm.default.constant_value() == 0):
                metric_costs["\0default"] = qm.default
        elif qm.is_minimize_sequential_plan_length():
            metric_costs = {a.name: None for a in pr.actions}  # every cost is 1
            metric_costs["\0unit"] = True
        elif qm.is_maximize_expression_on_final_state():
            loc = prob.find(r"\(\s*:metric\b") if prob is not None else None
            raise PDDLError("(:metric maximize ...) is not supported: hybrid minimizes action "
                            "costs", file=prob.path if prob else None,
                            line=loc[0] if loc else None, column=loc[1] if loc else None)
    return metric_costs


@dataclass
class _Lifted:
    """What step 3 reads from the actions."""

    schemas: list[Schema]
    effect_preds: set[int]
    cost_fluents: set[str]


def _read_schemas(pr, dom: SourceText, u: _Universe, up_conv: FromUP,
                  metric_costs: dict[str, Any] | None, features: set[str]) -> _Lifted:
    """Step 3: each action as a Schema (literals, (in)equalities, ADL parts, costs)."""
    out = _Lifted([], set(), set())
    for act in pr.actions:
        if not hasattr(act, "preconditions") or not hasattr(act, "effects"):
            loc = dom.find(r"\(\s*:durative-action\s+" + re.escape(act.name)) \
                or _action_loc(dom, act.name)
            raise PDDLError(f"action '{act.name}': unsupported PDDL feature: durative actions "
                            "(only instantaneous actions are supported)", file=dom.path,
                            line=loc[0] if loc else None, column=loc[1] if loc else None)
        try:
            sc = _read_schema(act, u, up_conv, metric_costs, features, out)
        except _Unsupported as exc:
            loc = _action_loc(dom, act.name)
            raise PDDLError(f"action '{act.name}': unsupported {exc.args[0]}", file=dom.path,
                            line=loc[0] if loc else None, column=loc[1] if loc else None) from None
        except KeyError as exc:
            loc = _action_loc(dom, act.name)
            raise PDDLError(f"action '{act.name}': unknown name {exc}", file=dom.path,
                            line=loc[0] if loc else None) from None
        if sc.complex:
            features.add("ADL preconditions")
        out.schemas.append(sc)
    return out


def _read_schema(act, u: _Universe, up_conv: FromUP, metric_costs: dict[str, Any] | None,
                 features: set[str], out: _Lifted) -> Schema:
    pid, num_fl = u.pid, u.num_fl
    pidx = {p.name: i for i, p in enumerate(act.parameters)}
    sc = Schema(act.name, tuple(p.name for p in act.parameters),
                tuple(p.type.name for p in act.parameters))
    nvar = [len(pidx)]
    for pre in act.preconditions:
        for f in conjuncts(up_conv.formula(pre, pidx, nvar)):
            if not is_literal(f):
                sc.complex.append(f)
                continue
            lit = _lit_of(f)
            if isinstance(lit, bool):
                sc.never |= not lit
            elif isinstance(lit, tuple):
                sc.eqs.append(lit)
            else:
                sc.pre.append(lit)
    cost_terms = []
    for e in act.effects:
        fe = e.fluent
        if e.is_increase() and fe.fluent().name in num_fl and fe.fluent().arity == 0 \
                and fe.fluent().name.lower() == "total-cost" and not e.is_conditional() \
                and not e.is_forall():
            out.cost_fluents.add(fe.fluent().name)
            cost_terms.append(e.value)
            continue
        if not e.is_assignment() or fe.fluent().name not in pid:
            raise _Unsupported(f"PDDL feature: numeric effect on '{fe}' "
                               "(only (increase (total-cost) ...) is read)")
        if not (e.value.is_true() or e.value.is_false()):
            raise _Unsupported(f"effect value '{e.value}'")
        if e.is_conditional() or e.is_forall():
            var = dict(pidx)
            vs = []
            for v in (e.forall if e.is_forall() else ()):
                var[v.name] = nvar[0]
                vs.append((nvar[0], v.type.name))
                nvar[0] += 1
            cond = up_conv.formula(e.condition, var, nvar) if e.is_conditional() else ("T",)
            lit = Lit(pid[fe.fluent().name], tuple(up_conv.arg(a, var) for a in fe.args), True)
            out.effect_preds.add(lit.pred)
            sc.ceffs.append((tuple(vs), cond, lit, bool(e.value.is_true())))
            features.add("conditional effects" if e.is_conditional() else "universal effects")
            continue
        lit = Lit(pid[fe.fluent().name], tuple(up_conv.arg(a, pidx) for a in fe.args), True)
        out.effect_preds.add(lit.pred)
        if e.value.is_true():
            sc.adds.append(lit)
        else:
            sc.dels.append(lit)
    if metric_costs is not None and not cost_terms:
        if "\0unit" in metric_costs:
            cost_terms = [1]
        elif act.name in metric_costs:
            cost_terms = [metric_costs[act.name]]
        elif "\0default" in metric_costs:
            cost_terms = [metric_costs["\0default"]]
    sc.cost = cost_terms or None
    return sc


def _derived_preds(derived: Sequence[Any], u: _Universe, effect_preds: set[int],
                   dom: SourceText) -> set[int]:
    """Step 4: the derived predicates, checked: declared, and changed by no action."""
    pid = u.pid
    for r in derived:
        if r.pred not in pid:
            raise PDDLError(f"derived predicate '{r.pred}' is not declared in (:predicates ...)",
                            file=dom.path, line=r.line, column=r.column)
        if pid[r.pred] in effect_preds:
            raise PDDLError(f"derived predicate '{r.pred}' is changed by an action effect "
                            "(derived predicates may only be derived)", file=dom.path,
                            line=r.line, column=r.column)
    return {pid[r.pred] for r in derived}


def _initial_values(pr, u: _Universe, derived_preds: set[int]
                    ) -> tuple[dict[int, list[int]], dict[str, dict[tuple[int, ...], float]]]:
    """Step 5: the true atoms' keys per predicate and the numeric functions' values."""
    true_keys: dict[int, list[int]] = {i: [] for i in range(len(u.preds))}
    num_vals: dict[str, dict[tuple[int, ...], float]] = {n: {} for n in u.num_fl}
    for fexp, val in pr.explicit_initial_values.items():
        f = fexp.fluent()
        args = tuple(u.oid[a.object().name] for a in fexp.args)
        if f.name in u.pid:
            if val.is_true() and u.pid[f.name] not in derived_preds:
                true_keys[u.pid[f.name]].append(u.key_py(u.pid[f.name], args))
        else:
            num_vals[f.name][args] = float(val.constant_value())
    return true_keys, num_vals


class _Statics:
    """Atom keys of literals over argument tables and the static relations they test
    against: what the join, the ADL grounding and the derived rules share."""

    def __init__(self, u: _Universe, static: list[bool], static_keys: dict[int, np.ndarray],
                 dom: SourceText) -> None:
        self.u, self.static, self.static_keys, self.dom = u, static, static_keys, dom
        self._tables: dict[int, np.ndarray] = {}

    def keys_for(self, lit: Lit, T: np.ndarray) -> np.ndarray:
        pow_r = self.u.pow_r
        k = np.full(len(T), lit.pred * pow_r[0], dtype=np.int64)
        for j, (kind, v) in enumerate(lit.args):
            col = T[:, v] if kind == "p" else v
            k = k + col * pow_r[j + 1]
        return k

    def static_holds(self, lit: Lit, T: np.ndarray) -> np.ndarray:
        sk = self.static_keys[lit.pred]
        k = self.keys_for(lit, T)
        if len(sk) == 0:
            return np.zeros(len(T), dtype=bool)
        pos = np.searchsorted(sk, k)
        pos[pos == len(sk)] = 0
        return sk[pos] == k

    def table(self, p: int) -> np.ndarray:
        """(n, arity) object ids of the true tuples of a static predicate."""
        t = self._tables.get(p)
        if t is None:
            sk, u = self.static_keys[p], self.u
            t = np.stack([(sk // u.pow_r[j + 1]) % u.radix for j in range(u.arity[p])], axis=1) \
                if u.arity[p] else np.zeros((len(sk), 0), np.int64)
            self._tables[p] = t
        return t

    def join(self, name: str, ptypes: Sequence[str], pre: list[Lit], eqs: list, never: bool,
             loc: tuple[int, int] | None) -> np.ndarray:
        return _join(name, ptypes, [l for l in pre if self.static[l.pred]], eqs, never,
                     self.u.dom_of, self.table, self.static_holds, self.u.radix, self.dom, loc)


def _ground_schemas(schemas: list[Schema], st: _Statics, inst: Instantiator, dom: SourceText
                    ) -> dict[int, dict[str, list]]:
    """Step 6: each schema's argument table by the join, narrowed by its ADL parts
    (returned per schema: the residual conditions and effects per row); row keys."""
    for sc in schemas:
        sc.args = st.join(sc.name, sc.param_types, sc.pre, sc.eqs, sc.never,
                          _action_loc(dom, sc.name))
    extra: dict[int, dict[str, list]] = {}  # schema -> per-row lists
    for s, sc in enumerate(schemas):
        if not sc.complex and not sc.ceffs:
            continue
        try:
            extra[s] = _ground_adl(sc, inst, st.u.key_py)
        except _Unsupported as exc:
            loc = _action_loc(dom, sc.name)
            raise PDDLError(f"action '{sc.name}': unsupported {exc.args[0]}", file=dom.path,
                            line=loc[0] if loc else None) from None
        keep = extra[s].pop("keep")
        sc.args = sc.args[keep]
    radix = st.u.radix
    for sc in schemas:
        rk = np.zeros(len(sc.args), dtype=np.int64)
        for j in range(len(sc.params)):
            rk = rk * radix + sc.args[:, j]
        sc.keys = rk
    return extra


# One schema's fluent atom keys: literal columns + the ADL rows' own lists
_Part = tuple[list[np.ndarray], Any]


def _fluent_parts(schemas: list[Schema], extra: dict[int, dict[str, list]], st: _Statics
                  ) -> tuple[list[_Part], list[_Part], list[_Part], list[_Part]]:
    """Step 7: per schema, the fluent keys of its positive and negative
    preconditions, adds and deletes (static literals were decided by the join)."""
    def lit_keys(sc: Schema, lits) -> list[np.ndarray]:
        return [st.keys_for(l, sc.args) for l in lits if not st.static[l.pred]]

    parts_pos, parts_neg, parts_add, parts_del = [], [], [], []
    for s, sc in enumerate(schemas):
        ex = extra.get(s)
        parts_pos.append((lit_keys(sc, [l for l in sc.pre if l.positive]), ex and ex["pos"]))
        parts_neg.append((lit_keys(sc, [l for l in sc.pre if not l.positive]), ex and ex["neg"]))
        parts_add.append((lit_keys(sc, sc.adds), ex and ex["add"]))
        parts_del.append((lit_keys(sc, sc.dels), ex and ex["del"]))
    return parts_pos, parts_neg, parts_add, parts_del


@dataclass
class _Goal:
    pos: list[int]  # fluent atom keys
    neg: list[int]
    rest: list[Any]  # residual ground formulas (keys)
    false: bool  # a static literal of it is false
    count: int  # goal conjuncts (0: no goal)


def _read_goal(pr, prob: SourceText | None, u: _Universe, up_conv: FromUP, st: _Statics,
               inst: Instantiator, features: set[str]) -> _Goal:
    """Step 8: the goal's fluent literals, static ones decided now, ADL parts ground."""
    g_ = _Goal([], [], [], False, 0)
    try:
        for g in pr.goals:
            for f in conjuncts(up_conv.formula(g, {}, [0])):
                if not is_literal(f):
                    g_.count += 1
                    gg = inst.ground(f, {})
                    if gg is False:
                        g_.false = True
                        continue
                    p_, n_, rest = split_literals(gg)
                    g_.pos.extend(p_)
                    g_.neg.extend(n_)
                    if rest is not None:
                        g_.rest.append(rest)
                    features.add("ADL goal")
                    continue
                lit = _lit_of(f)
                if isinstance(lit, bool):
                    g_.false |= not lit
                    g_.count += 0 if lit else 1
                    continue
                if isinstance(lit, tuple):
                    a, b, pos = lit
                    g_.false |= (a[1] == b[1]) != pos
                    g_.count += 1
                    continue
                g_.count += 1
                k = u.key_py(lit.pred, tuple(v for _, v in lit.args))
                if st.static[lit.pred]:
                    sk = st.static_keys[lit.pred]
                    held = bool(len(sk)) and bool(np.isin(k, sk))
                    g_.false |= held != lit.positive
                else:
                    (g_.pos if lit.positive else g_.neg).append(k)
    except _Unsupported as exc:
        loc = prob.find(r"\(\s*:goal\b") if prob is not None else None
        raise PDDLError(f"goal: unsupported {exc.args[0]}", file=prob.path if prob else None,
                        line=loc[0] if loc else None, column=loc[1] if loc else None) from None
    return g_


def _atom_numbering(init_fl: list[int], goal: _Goal, parts: Sequence[list[_Part]],
                    extra: dict[int, dict[str, list]], rules: list) -> np.ndarray:
    """Step 9: every fluent atom any part mentions, sorted: the atom numbering."""
    allk = [np.array(init_fl, dtype=np.int64), np.array(goal.pos + goal.neg, dtype=np.int64)]
    for group in parts:
        for cols, ex in group:
            allk.extend(cols)
            if ex:
                allk.append(np.array([k for row in ex for k in row], dtype=np.int64))
    formula_keys: list[int] = []
    for ex in extra.values():
        for g in ex["rest"]:
            keys_in(g, formula_keys)
        for conds in ex["cond"]:
            for cg, adds, dels in conds:
                keys_in(cg, formula_keys)
                formula_keys.extend(adds)
                formula_keys.extend(dels)
    for g in goal.rest:
        keys_in(g, formula_keys)
    for _, head, pos, neg, other in rules:
        allk.extend([head, pos.ravel(), neg.ravel()])
        for h, g in other:
            formula_keys.append(h)
            keys_in(g, formula_keys)
    allk.append(np.array(formula_keys, dtype=np.int64))
    allk = [k[k >= 0] for k in allk]
    return np.unique(np.concatenate(allk)) if allk else np.zeros(0, np.int64)


class _Rows:
    """Step 10: the parts as arrays over ground actions, in atom ids."""

    def __init__(self, atom_keys: np.ndarray, offsets: np.ndarray) -> None:
        self.atom_keys, self.offsets = atom_keys, offsets
        self.A = int(offsets[-1])

    def ids(self, k: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.atom_keys, k)

    def id1(self, k: int) -> int:
        return int(np.searchsorted(self.atom_keys, k))

    @staticmethod
    def matrix(cols: list[np.ndarray], ex: list[list[int]] | None, n: int) -> np.ndarray:
        """(n, w) atom keys of one schema's rows, -1 where a row has fewer."""
        w_ex = max((len(r) for r in ex), default=0) if ex else 0
        m = np.full((n, len(cols) + w_ex), -1, dtype=np.int64)
        for j, k in enumerate(cols):
            m[:, j] = k
        if w_ex and ex:
            for r, row in enumerate(ex):
                m[r, len(cols):len(cols) + len(row)] = row
        return m

    def padded(self, group: list[_Part], pad: int) -> np.ndarray:
        """(A, w) atom ids per action, sorted, padded (and repeats replaced) with ``pad``."""
        offsets = self.offsets
        mats = [self.matrix(cols, ex, int(offsets[s + 1] - offsets[s]))
                for s, (cols, ex) in enumerate(group)]
        width = max((m.shape[1] for m in mats), default=0)
        out = np.full((self.A, max(width, 1)), pad, dtype=np.int64)
        for s, m in enumerate(mats):
            lo, hi = offsets[s], offsets[s + 1]
            if hi > lo and m.shape[1]:
                out[lo:hi, :m.shape[1]] = np.where(m >= 0, self.ids(m), pad)
        out.sort(axis=1)
        if out.shape[1] > 1:  # a repeated atom in one row (x = y) counts once
            dup = np.zeros(out.shape, dtype=bool)
            dup[:, 1:] = out[:, 1:] == out[:, :-1]
            out[dup] = pad
            out.sort(axis=1)
        return out

    def csr(self, group: list[_Part]) -> tuple[np.ndarray, np.ndarray]:
        """The atom ids per action as (ptr, idx), each row sorted and without repeats."""
        offsets = self.offsets
        counts = np.zeros(self.A, dtype=np.int64)
        blocks = []
        for s, (cols, ex) in enumerate(group):
            lo, hi = offsets[s], offsets[s + 1]
            if hi == lo:
                continue
            mk = self.matrix(cols, ex, int(hi - lo))
            m = np.where(mk >= 0, self.ids(mk), -1)
            m.sort(axis=1)
            # drop duplicate atoms within a row (e.g. (clear ?x) (clear ?y) with x = y)
            drop = m < 0
            if m.shape[1] > 1:
                drop[:, 1:] |= m[:, 1:] == m[:, :-1]
            counts[lo:hi] = (~drop).sum(axis=1)
            blocks.append(m[~drop])
        ptr = np.zeros(self.A + 1, dtype=np.int64)
        ptr[1:] = np.cumsum(counts)
        idx = np.concatenate(blocks) if blocks else np.zeros(0, np.int64)
        return ptr, idx


def _residuals(rows: _Rows, extra: dict[int, dict[str, list]], rules: list, goal: _Goal
               ) -> tuple[dict[int, Any], dict[int, list[CondEffect]], list[DerivedLayer], Any]:
    """Step 11: ADL conditions, conditional effects, derived layers and the goal's
    residual formula, in atom ids."""
    F = len(rows.atom_keys)
    ids, id1 = rows.ids, rows.id1
    pre_formula: dict[int, Any] = {}
    cond_effects: dict[int, list[CondEffect]] = {}
    for s, ex in extra.items():
        lo = int(rows.offsets[s])
        for r, g in enumerate(ex["rest"]):
            if g is not None:
                pre_formula[lo + r] = to_ids(g, id1)
        for r, conds in enumerate(ex["cond"]):
            if conds:
                lst = []
                for cg, adds, dels in conds:
                    p_, n_, rest = split_literals(cg)
                    lst.append(CondEffect(ids(np.array(p_, np.int64)), ids(np.array(n_, np.int64)),
                                          to_ids(rest, id1), ids(np.array(adds, np.int64)),
                                          ids(np.array(dels, np.int64))))
                cond_effects[lo + r] = lst
    layers: list[DerivedLayer] = []
    for _, head, pos, neg, other in rules:
        layers.append(DerivedLayer(
            ids(head), np.where(pos >= 0, ids(pos), F), np.where(neg >= 0, ids(neg), F + 1),
            [(id1(h), to_ids(g, id1)) for h, g in other]))
    goal_formula = None
    if goal.rest:
        goal_formula = to_ids(goal.rest[0] if len(goal.rest) == 1 else ("and", tuple(goal.rest)),
                              id1)
    return pre_formula, cond_effects, layers, goal_formula


def _costs(schemas: list[Schema], offsets: np.ndarray, has_costs: bool, u: _Universe,
           num_vals: dict[str, dict[tuple[int, ...], float]], dom: SourceText,
           features: set[str]) -> np.ndarray:
    """Step 12: each ground action's cost (1 without action costs), never negative."""
    A = int(offsets[-1])
    if not has_costs:
        return np.ones(A, dtype=float)
    cost = np.zeros(A, dtype=float)
    for s, sc in enumerate(schemas):
        lo, hi = offsets[s], offsets[s + 1]
        if sc.cost is None or hi == lo:
            continue
        pidx = {p: i for i, p in enumerate(sc.params)}
        try:
            tot = np.zeros(hi - lo)
            for term in sc.cost:
                tot = tot + (np.full(hi - lo, float(term)) if isinstance(term, int | float)
                             else _eval_num(term, sc.args, pidx, u.oid, num_vals, u.radix))
        except _Unsupported as exc:
            loc = _action_loc(dom, sc.name)
            raise PDDLError(f"action '{sc.name}': unsupported cost {exc.args[0]}",
                            file=dom.path, line=loc[0] if loc else None) from None
        cost[lo:hi] = tot
    if (cost < 0).any():
        a = int(np.flatnonzero(cost < 0)[0])
        s = int(np.searchsorted(offsets, a, side="right") - 1)
        loc = _action_loc(dom, schemas[s].name)
        raise PDDLError(f"action '{schemas[s].name}' has a negative cost ({cost[a]:g})",
                        file=dom.path, line=loc[0] if loc else None)
    features.add("action costs")
    return cost


def _atom_tables(atom_keys: np.ndarray, u: _Universe) -> tuple[np.ndarray, np.ndarray]:
    """Step 13: each atom's predicate and arguments (-1 past its arity), decoded."""
    F, max_arity = len(atom_keys), u.max_arity
    atom_pred = atom_keys // u.pow_r[0]
    atom_args = np.full((F, max(max_arity, 1)), -1, dtype=np.int64)
    for j in range(max_arity):
        atom_args[:, j] = (atom_keys // u.pow_r[j + 1]) % u.radix
    ar_of = np.array(u.arity + [0], dtype=np.int64)[atom_pred] if F else np.zeros(0, np.int64)
    for j in range(max_arity):
        atom_args[ar_of <= j, j] = -1
    return atom_pred, atom_args


def ground(up_problem, dom: SourceText, prob: SourceText | None = None,
           derived: Sequence[Any] = ()) -> Grounding:
    """Ground every action of a unified-planning Problem once.

    ``derived``: the ``(:derived ...)`` rules read beside unified-planning
    (:class:`hybrid.symbolic.sexpr.DerivedRule`). The steps, in order: number
    the universe, read the metric and the schemas, find the static predicates
    and the initial state, join each schema over its parameters, collect the
    fluent parts and the goal, number the atoms, and lay everything out as
    arrays over ground actions."""
    pr = up_problem
    features: set[str] = set()
    u = _universe(pr, dom)
    up_conv = FromUP(u.pid, u.oid, set(u.num_fl))
    metric_costs = _metric_costs(pr, prob)
    lifted = _read_schemas(pr, dom, u, up_conv, metric_costs, features)
    schemas = lifted.schemas
    derived_preds = _derived_preds(derived, u, lifted.effect_preds, dom)
    if derived:
        features.add("derived predicates")
    n_pred = len(u.preds)
    static = [i not in lifted.effect_preds and i not in derived_preds for i in range(n_pred)]
    has_costs = bool(lifted.cost_fluents) or metric_costs is not None

    true_keys, num_vals = _initial_values(pr, u, derived_preds)
    static_keys = {i: np.unique(np.array(true_keys[i], dtype=np.int64))
                   for i in range(n_pred) if static[i]}
    inst = Instantiator(u.dom_of, static, static_keys, u.key_py)
    st = _Statics(u, static, static_keys, dom)
    extra = _ground_schemas(schemas, st, inst, dom)
    offsets = np.zeros(len(schemas) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(sc.args) for sc in schemas])
    parts = _fluent_parts(schemas, extra, st)
    goal = _read_goal(pr, prob, u, up_conv, st, inst, features)
    rules = _ground_derived(derived, u.pid, u.arity, u.oid, set(u.dom_of), dom, static, inst,
                            u.key_py, st.keys_for, st.join) if derived else []

    init_fl = [k for i in range(n_pred) if not static[i] for k in true_keys[i]]
    atom_keys = _atom_numbering(init_fl, goal, parts, extra, rules)
    F = len(atom_keys)
    rows = _Rows(atom_keys, offsets)
    parts_pos, parts_neg, parts_add, parts_del = parts
    pre_pos = rows.padded(parts_pos, F)
    pre_neg = rows.padded(parts_neg, F + 1)
    add_ptr, add_idx = rows.csr(parts_add)
    del_ptr, del_idx = rows.csr(parts_del)
    pre_formula, cond_effects, layers, goal_formula = _residuals(rows, extra, rules, goal)
    cost = _costs(schemas, offsets, has_costs, u, num_vals, dom, features)
    undefined = np.isnan(cost)
    if undefined.any():  # never applicable, even relaxed: a precondition on slot F+1 (false)
        if (pre_pos[undefined, -1] < F).any():
            pre_pos = np.c_[pre_pos, np.full(len(pre_pos), F, dtype=np.int64)]
        pre_pos[undefined, -1] = F + 1
        cost[undefined] = 0.0

    init = np.zeros(F, dtype=bool)
    if init_fl:
        init[rows.ids(np.array(init_fl, dtype=np.int64))] = True
    atom_pred, atom_args = _atom_tables(atom_keys, u)
    is_derived = [i in derived_preds for i in range(n_pred)]
    der_atoms = np.flatnonzero(np.array(is_derived + [False], dtype=bool)[atom_pred]) if F \
        else np.zeros(0, np.int64)
    if any(not lit.positive for sc in schemas for lit in sc.pre) or goal.neg:
        features.add("negative preconditions")

    return Grounding(
        objects=u.names, obj_type=u.obj_type, types=u.types, preds=u.preds,
        arity=u.arity, static=static, schemas=schemas, offsets=offsets, atom_keys=atom_keys,
        atom_pred=atom_pred, atom_args=atom_args, pre_pos=pre_pos, pre_neg=pre_neg,
        add_ptr=add_ptr, add_idx=add_idx, del_ptr=del_ptr, del_idx=del_idx, cost=cost,
        init=init, goal_pos=rows.ids(np.array(goal.pos, dtype=np.int64)),
        goal_neg=rows.ids(np.array(goal.neg, dtype=np.int64)), goal_false=goal.false,
        has_goal=goal.count > 0, static_keys=static_keys, radix=u.radix, max_arity=u.max_arity,
        has_costs=has_costs, pre_formula=pre_formula, cond_effects=cond_effects,
        goal_formula=goal_formula, derived=layers, derived_atoms=der_atoms,
        is_derived=is_derived, features=tuple(sorted(features)),
    )


def _join(name: str, ptypes: Sequence[str], pre: list[Lit], eqs: list, never: bool, dom_of,
          table, static_holds, radix: int, dom: SourceText,
          loc: tuple[int, int] | None) -> np.ndarray:
    """The ground argument rows of one schema: rows sorted lexicographically.

    The join order: each step binds the parameter that keeps the fewest rows,
    estimated from the static relations: a parameter that a positive static
    literal links to already-bound ones is generated from that relation (a
    sort-merge join: only the tuples that exist), any other is crossed with its
    type's objects (narrowed first to the values the static literals allow).
    Every static literal and (in)equality filters as soon as its parameters
    are bound."""
    ar = len(ptypes)
    if never:
        return np.zeros((0, ar), dtype=np.int64)
    D: list[np.ndarray] = []
    for j, t in enumerate(ptypes):
        d = dom_of.get(t)
        if d is None:
            raise PDDLError(f"action '{name}': unknown type '{t}'", file=dom.path)
        D.append(d)

    def rows_of(lit: Lit) -> np.ndarray:
        """The static tuples consistent with the literal's constants and repeated params."""
        t = table(lit.pred)
        keep = np.ones(len(t), dtype=bool)
        first: dict[int, int] = {}
        for i, (kind, v) in enumerate(lit.args):
            if kind == "c":
                keep &= t[:, i] == v
            elif v in first:
                keep &= t[:, i] == t[:, first[v]]
            else:
                first[v] = i
        return t[keep]

    pos_lits = [l for l in pre if l.positive]
    rows = {id(l): rows_of(l) for l in pos_lits}
    for l in pos_lits:  # narrow each parameter to the values its static literals allow
        r = rows[id(l)]
        for i, (kind, v) in enumerate(l.args):
            if kind == "p":
                D[v] = D[v][np.isin(D[v], r[:, i])]
    pending: list[tuple[set[int], str, Any]] = []
    for l in pre:
        pending.append(({v for k, v in l.args if k == "p"}, "s", l))
    for a, b, pos in eqs:
        pending.append(({v for k, v in (a, b) if k == "p"}, "e", (a, b, pos)))

    def apply(T: np.ndarray, col: dict[int, int], bound: set[int]) -> np.ndarray:
        nonlocal pending
        rest = []
        for need, kind, c in pending:
            if not need <= bound:
                rest.append((need, kind, c))
                continue
            if len(T) == 0:
                continue
            if kind == "s":
                lit = Lit(c.pred, tuple((k, col[v]) if k == "p" else (k, v) for k, v in c.args),
                          c.positive)
                m = static_holds(lit, T)
                T = T[m if c.positive else ~m]
            else:
                a, b, pos = c
                va = T[:, col[a[1]]] if a[0] == "p" else np.full(len(T), a[1])
                vb = T[:, col[b[1]]] if b[0] == "p" else np.full(len(T), b[1])
                T = T[(va == vb) == pos]
        pending = rest
        return T

    T = np.zeros((1, 0), dtype=np.int64)
    col: dict[int, int] = {}
    bound: set[int] = set()
    T = apply(T, col, bound)  # constant-only literals
    while len(bound) < ar:
        K = len(T)
        best: tuple[float, int, Any] | None = None
        for j in range(ar):
            if j in bound:
                continue
            cand: tuple[float, int, Any] = (float(K) * len(D[j]), j, None)
            for l in pos_lits:
                ps = [v for k, v in l.args if k == "p"]
                if j not in ps or not set(ps) - {j} <= bound:
                    continue
                r = rows[id(l)]
                bp = [i for i, (k, v) in enumerate(l.args) if k == "p" and v != j]
                if bp:
                    nk = len(np.unique(_row_keys(r[:, bp], radix))) if len(r) else 1
                    est = K * len(r) / max(nk, 1)
                else:
                    est = float(K) * len(r)
                if est < cand[0]:
                    cand = (est, j, l)
            if best is None or cand[0] < best[0]:
                best = cand
        assert best is not None
        _, j, via = best
        n = len(bound)
        if via is None:
            d = D[j]
            if K * len(d) > MAX_JOIN_ROWS:
                raise _too_many(name, K * len(d), n + 1, ar, dom, loc)
            T = np.hstack([np.repeat(T, len(d), axis=0), np.tile(d, K)[:, None]])
        else:
            r = rows[id(via)]
            jpos = next(i for i, (k, v) in enumerate(via.args) if k == "p" and v == j)
            r = r[np.isin(r[:, jpos], D[j])]
            bp = [i for i, (k, v) in enumerate(via.args) if k == "p" and v != j]
            # distinct (bound values, j value) pairs of the relation
            proj = np.unique(r[:, bp + [jpos]], axis=0) if len(r) else r[:, bp + [jpos]]
            rk = _row_keys(proj[:, :-1], radix)
            order = np.argsort(rk, kind="stable")
            rk, proj = rk[order], proj[order]
            tk = _row_keys(T[:, [col[via.args[i][1]] for i in bp]], radix) if bp \
                else np.zeros(K, np.int64)
            lo = np.searchsorted(rk, tk, side="left")
            cnt = np.searchsorted(rk, tk, side="right") - lo
            total = int(cnt.sum())
            if total > MAX_JOIN_ROWS:
                raise _too_many(name, total, n + 1, ar, dom, loc)
            take = np.repeat(lo - cnt.cumsum() + cnt, cnt) + np.arange(total)
            T = np.hstack([np.repeat(T, cnt, axis=0), proj[take, -1][:, None]])
        col[j] = n
        bound.add(j)
        T = apply(T, col, bound)
    T = T.reshape(len(T), len(bound))
    out = T[:, [col[j] for j in range(ar)]] if ar else T
    if len(out) > 1 and ar:
        out = out[np.lexsort(out.T[::-1])]
    return np.ascontiguousarray(out)


def _row_keys(M: np.ndarray, radix: int) -> np.ndarray:
    k = np.zeros(len(M), dtype=np.int64)
    for j in range(M.shape[1]):
        k = k * radix + M[:, j]
    return k


def _too_many(name, n, j, ar, dom, loc) -> PDDLError:
    return PDDLError(
        f"action '{name}' has {n:,} candidate groundings after {j} of its {ar} parameters "
        f"(limit {MAX_JOIN_ROWS:,}); add static preconditions or types that restrict its "
        "parameters", file=dom.path, line=loc[0] if loc else None)


def _ground_adl(sc: Schema, inst: Instantiator, key_py) -> dict[str, list]:
    """Per ground action of an ADL schema: residual precondition, effects.

    Quantifiers are expanded over objects and static atoms evaluated here, so
    what remains is a formula over fluent atoms (often just more literals, which
    join the bitset arrays)."""
    import itertools

    K = len(sc.args)
    keep = np.ones(K, dtype=bool)
    out: dict[str, list] = {"pos": [], "neg": [], "rest": [], "add": [], "del": [], "cond": []}
    pre = ("and", tuple(sc.complex)) if sc.complex else None
    doms = [[inst.dom.get(t) for _, t in vs] for vs, _, _, _ in sc.ceffs]
    for vs_d in doms:
        if any(d is None for d in vs_d):
            raise _Unsupported("unknown type in a forall effect")
    rows = sc.args.tolist()
    for r, row in enumerate(rows):
        env = dict(enumerate(row))
        pos: list[int] = []
        neg: list[int] = []
        rest = None
        if pre is not None:
            g = inst.ground(pre, env)
            if g is False:
                keep[r] = False
                continue
            pos, neg, rest = split_literals(g)
        adds: list[int] = []
        dels: list[int] = []
        conds: dict[Any, tuple[list[int], list[int]]] = {}
        for (vs, cond, lit, is_add), vs_d in zip(sc.ceffs, doms):
            for combo in itertools.product(*(d or () for d in vs_d)):
                e = env
                if vs:
                    e = dict(env)
                    for (v, _), o in zip(vs, combo):
                        e[v] = o
                cg = inst.ground(cond, e)
                if cg is False:
                    continue
                k = key_py(lit.pred, tuple(e[v] if kind == "p" else v for kind, v in lit.args))
                if cg is True:
                    (adds if is_add else dels).append(k)
                else:
                    a_, d_ = conds.setdefault(cg, ([], []))
                    (a_ if is_add else d_).append(k)
        out["pos"].append(pos)
        out["neg"].append(neg)
        out["rest"].append(rest)
        out["add"].append(adds)
        out["del"].append(dels)
        out["cond"].append([(cg, a_, d_) for cg, (a_, d_) in conds.items()])
    out["keep"] = keep  # type: ignore[assignment]
    return out


DNF_CAP = 256  # conjunctions per ground rule body before it is kept as a formula


def _ground_derived(rules, pid, arity, oid, type_names, dom, static, inst, key_py, keys_for,
                    join) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, list]]:
    """Ground, stratified derived rules: [(stratum, head keys, pos keys, neg keys, other)].

    A rule's top-level existential variables become extra join columns (a rule
    with an existential body is the union of its instances), so the static
    literals under them prune as for actions."""
    lifted = []
    dep: dict[int, dict[int, set[bool]]] = {}
    derived_p = {pid[r.pred] for r in rules}
    for r in rules:
        var = {}
        ptypes = []
        for i, (v, t) in enumerate(r.params):
            if t not in type_names:
                raise PDDLError(f"(:derived ({r.pred} ...)): unknown type '{t}'", file=dom.path,
                                line=r.line, column=r.column)
            var[v] = i
            ptypes.append(t)
        p = pid[r.pred]
        if len(r.params) != arity[p]:
            raise PDDLError(f"(:derived ({r.pred} ...)): '{r.pred}' takes {arity[p]} "
                            f"argument(s), {len(r.params)} given", file=dom.path, line=r.line,
                            column=r.column)
        conv = FromSExpr(pid, arity, oid, type_names, dom, r)
        nvar = [len(var)]
        body = conv.formula(r.body, var, nvar)
        # lift top-level existentials into columns
        cols = {i: i for i in range(len(var))}
        parts, stack = [], conjuncts(body)
        while stack:
            f = stack.pop(0)
            if f[0] == "any":
                for v, t in f[1]:
                    if t not in type_names:
                        raise PDDLError(f"(:derived ({r.pred} ...)): unknown type '{t}'",
                                        file=dom.path, line=r.line, column=r.column)
                    cols[v] = len(ptypes)
                    ptypes.append(t)
                stack.extend(conjuncts(f[2]))
            else:
                parts.append(f)
        d: dict[int, set[bool]] = {}
        for f in parts:
            preds_in(f, d)
        dep.setdefault(p, {})
        for q, pols in d.items():
            if q in derived_p:
                dep[p].setdefault(q, set()).update(pols)
        lifted.append((r, p, cols, ptypes, parts))

    # stratify: stratum(p) >= stratum(q) for a positive use, > for a negative one
    stratum = {p: 0 for p in derived_p}
    for _ in range(len(derived_p) + 1):
        changed = False
        for p, qs in dep.items():
            for q, pols in qs.items():
                need = stratum[q] + (1 if False in pols else 0)
                if stratum[p] < need:
                    stratum[p] = need
                    changed = True
        if not changed:
            break
    else:
        r = rules[0]
        raise PDDLError("derived predicates are not stratifiable (a predicate depends "
                        "negatively on itself through its rules)", file=dom.path, line=r.line,
                        column=r.column)
    if any(s > len(derived_p) for s in stratum.values()):
        r = rules[0]
        raise PDDLError("derived predicates are not stratifiable", file=dom.path, line=r.line)

    out_by: dict[int, list] = {}
    for r, p, cols, ptypes, parts in lifted:
        def remap(a, cols=cols):
            return ("p", cols[a[1]]) if a[0] == "p" else a

        pre, eqs, complex_, never = [], [], [], False
        for f in parts:
            if f[0] == "lit" and all(k == "c" or v in cols for k, v in f[2]):
                pre.append(Lit(f[1], tuple(remap(a) for a in f[2]), f[3]))
            elif f[0] == "eq" and all(a[0] == "c" or a[1] in cols for a in (f[1], f[2])):
                eqs.append((remap(f[1]), remap(f[2]), f[3]))
            elif f[0] == "T":
                continue
            elif f[0] == "F":
                never = True
            else:
                complex_.append(f)
        T = join(f"(:derived {r.pred})", ptypes, pre, eqs, never, (r.line, r.column))
        head = Lit(p, tuple(("p", i) for i in range(len(r.params))), True)
        hk = keys_for(head, T)
        flu = [l for l in pre if not static[l.pred]]
        pos_cols = [keys_for(l, T) for l in flu if l.positive]
        neg_cols = [keys_for(l, T) for l in flu if not l.positive]
        st = stratum[p]
        acc = out_by.setdefault(st, [[], [], [], []])
        if not complex_:
            acc[0].append(hk)
            acc[1].append(np.stack(pos_cols, axis=1) if pos_cols else np.zeros((len(T), 0), np.int64))
            acc[2].append(np.stack(neg_cols, axis=1) if neg_cols else np.zeros((len(T), 0), np.int64))
            continue
        inv = {v: c for v, c in cols.items()}
        body = ("and", tuple(complex_))
        P = np.stack(pos_cols, axis=1) if pos_cols else np.zeros((len(T), 0), np.int64)
        N = np.stack(neg_cols, axis=1) if neg_cols else np.zeros((len(T), 0), np.int64)
        heads, ps, ns = [], [], []
        for i, row in enumerate(T.tolist()):
            env = {v: row[c] for v, c in inv.items()}
            try:
                g = inst.ground(body, env)
            except _Unsupported as exc:
                raise PDDLError(f"(:derived ({r.pred} ...)): unsupported {exc.args[0]}",
                                file=dom.path, line=r.line) from None
            if g is False:
                continue
            conj = dnf(g, DNF_CAP)
            if conj is None:
                acc[3].append((int(hk[i]), ("and", tuple([("l", int(k), True) for k in P[i]]
                                                          + [("l", int(k), False) for k in N[i]]
                                                          + [g]))))
                continue
            for cp, cn in conj:
                heads.append(int(hk[i]))
                ps.append(P[i].tolist() + cp)
                ns.append(N[i].tolist() + cn)
        if heads:
            acc[0].append(np.array(heads, np.int64))
            acc[1].append(_ragged(ps))
            acc[2].append(_ragged(ns))
    out = []
    for st in sorted(out_by):
        h, P, N, other = out_by[st]
        heads_st = np.concatenate(h) if h else np.zeros(0, np.int64)
        out.append((st, heads_st, _hcat(P, len(heads_st)), _hcat(N, len(heads_st)), other))
    return out


def _ragged(rows: list[list[int]]) -> np.ndarray:
    w = max((len(r) for r in rows), default=0)
    m = np.full((len(rows), w), -1, dtype=np.int64)
    for i, r in enumerate(rows):
        m[i, :len(r)] = r
    return m


def _hcat(mats: list[np.ndarray], n: int) -> np.ndarray:
    """Stack (k_i, w_i) key matrices to (n, max w) with -1 padding."""
    w = max((m.shape[1] for m in mats), default=0)
    out = np.full((n, max(w, 1)), -1, dtype=np.int64)
    r = 0
    for m in mats:
        out[r:r + len(m), :m.shape[1]] = m
        r += len(m)
    return out


def _eval_num(node, T: np.ndarray, pidx, oid, num_vals, radix: int) -> np.ndarray:
    """A cost expression over the rows of a ground argument table."""
    K = len(T)
    rec = lambda n: _eval_num(n, T, pidx, oid, num_vals, radix)
    if node.is_int_constant() or node.is_real_constant():
        return np.full(K, float(node.constant_value()))
    if node.is_plus():
        return sum((rec(a) for a in node.args), np.zeros(K))
    if node.is_times():
        out = np.ones(K)
        for a in node.args:
            out = out * rec(a)
        return out
    if node.is_minus():
        return rec(node.arg(0)) - rec(node.arg(1))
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
        if not cols:
            if () not in table:
                raise _Unsupported(f"'{node}': no initial value")
            return np.full(K, table[()])
        tk = np.array([_tuple_key(t, radix) for t in table], dtype=np.int64)
        tv = np.array(list(table.values()), dtype=float)
        order = np.argsort(tk)
        tk, tv = tk[order], tv[order]
        q = _row_keys(np.stack(cols, axis=1), radix)
        pos = np.searchsorted(tk, q)
        pos[pos >= len(tk)] = 0
        ok = tk[pos] == q if len(tk) else np.zeros(K, dtype=bool)
        # an undefined fluent makes the ground action inapplicable (PDDL 2.1), as in
        # IPC-2008 elevators: travel-slow is given only for floors a lift can serve
        return np.where(ok, tv[pos] if len(tk) else 0.0, np.nan)
    raise _Unsupported(f"'{node}'")


def _tuple_key(t: tuple[int, ...], radix: int) -> int:
    k = 0
    for a in t:
        k = k * radix + a
    return k
