"""ADL conditions for the grounder: lifted formulas, ground-time quantifier expansion.

A lifted formula is a tuple in negation normal form:

* ``("lit", pred, args, positive)`` with args ``("p", var)`` / ``("c", object id)``
* ``("eq", a, b, positive)``
* ``("and", children)``, ``("or", children)``
* ``("T",)``, ``("F",)``
* ``("all", ((var, type), ...), body)``, ``("any", ((var, type), ...), body)``

Variables are integers: an action's parameters first, then each quantified
variable a fresh one. :func:`instantiate` substitutes one binding, expands the
quantifiers over the objects of their types, evaluates static atoms and
equalities, and simplifies, giving a ground formula: ``True``/``False``,
``("l", atom key, positive)``, ``("and", ...)``, ``("or", ...)``. After the atoms
are numbered, :func:`to_ids` replaces keys by atom ids; :func:`holds` evaluates a
ground formula on a state's bool array.

Two front ends make lifted formulas: :class:`FromUP` reads unified-planning's
FNodes (actions, goals), :class:`FromSExpr` reads ``(:derived ...)`` bodies that
unified-planning cannot read.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hybrid.errors import PDDLError

TRUE = ("T",)
FALSE = ("F",)


class Unsupported(Exception):
    pass


def negate(f):
    k = f[0]
    if k == "lit":
        return ("lit", f[1], f[2], not f[3])
    if k == "eq":
        return ("eq", f[1], f[2], not f[3])
    if k == "and":
        return ("or", tuple(negate(c) for c in f[1]))
    if k == "or":
        return ("and", tuple(negate(c) for c in f[1]))
    if k == "T":
        return FALSE
    if k == "F":
        return TRUE
    if k == "all":
        return ("any", f[1], negate(f[2]))
    if k == "any":
        return ("all", f[1], negate(f[2]))
    raise AssertionError(k)


def conjuncts(f) -> list:
    """Top-level conjuncts (nested ands flattened)."""
    if f[0] == "and":
        out = []
        for c in f[1]:
            out.extend(conjuncts(c))
        return out
    return [f]


def is_literal(f) -> bool:
    return f[0] in ("lit", "eq", "T", "F")


def preds_in(f, out: dict[int, set[bool]]) -> None:
    """pred -> the polarities it occurs with."""
    k = f[0]
    if k == "lit":
        out.setdefault(f[1], set()).add(f[3])
    elif k in ("and", "or"):
        for c in f[1]:
            preds_in(c, out)
    elif k in ("all", "any"):
        preds_in(f[2], out)


class FromUP:
    """unified-planning FNode -> lifted formula."""

    def __init__(self, pid: dict[str, int], oid: dict[str, int], numeric: set[str]):
        self.pid, self.oid, self.numeric = pid, oid, numeric

    def arg(self, node, var: dict[str, int]):
        if node.is_parameter_exp():
            return ("p", var[node.parameter().name])
        if node.is_variable_exp():
            return ("p", var[node.variable().name])
        if node.is_object_exp():
            return ("c", self.oid[node.object().name])
        raise Unsupported(f"argument '{node}'")

    def formula(self, node, var: dict[str, int], nvar: list[int]):
        """nvar: [next free variable index], advanced by quantifiers."""
        if node.is_not():
            return negate(self.formula(node.arg(0), var, nvar))
        if node.is_and():
            return ("and", tuple(self.formula(a, var, nvar) for a in node.args))
        if node.is_or():
            return ("or", tuple(self.formula(a, var, nvar) for a in node.args))
        if node.is_implies():
            return ("or", (negate(self.formula(node.arg(0), var, nvar)),
                           self.formula(node.arg(1), var, nvar)))
        if node.is_iff():
            a, b = (self.formula(x, var, nvar) for x in node.args)
            return ("or", (("and", (a, b)), ("and", (negate(a), negate(b)))))
        if node.is_exists() or node.is_forall():
            inner = dict(var)
            vs = []
            for v in node.variables():
                inner[v.name] = nvar[0]
                vs.append((nvar[0], v.type.name))
                nvar[0] += 1
            body = self.formula(node.arg(0), inner, nvar)
            return ("any" if node.is_exists() else "all", tuple(vs), body)
        if node.is_fluent_exp():
            f = node.fluent()
            if f.name not in self.pid:
                raise Unsupported(f"numeric fluent '{f.name}' in a condition")
            return ("lit", self.pid[f.name], tuple(self.arg(a, var) for a in node.args), True)
        if node.is_equals():
            return ("eq", self.arg(node.arg(0), var), self.arg(node.arg(1), var), True)
        if node.is_bool_constant():
            return TRUE if node.bool_constant_value() else FALSE
        raise Unsupported(f"condition '{node}'")


class FromSExpr:
    """A ``(:derived ...)`` body (nested token lists) -> lifted formula."""

    def __init__(self, pid: dict[str, int], arity: list[int], oid: dict[str, int],
                 types: set[str], src, rule):
        self.pid, self.arity, self.oid, self.types = pid, arity, oid, types
        self.src, self.rule = src, rule

    def fail(self, msg: str) -> PDDLError:
        return PDDLError(f"(:derived ({self.rule.pred} ...)): {msg}", file=self.src.path,
                         line=self.rule.line, column=self.rule.column)

    def arg(self, t, var: dict[str, int]):
        if not isinstance(t, str):
            raise self.fail(f"expected a variable or an object, found {_show(t)}")
        if t.startswith("?"):
            if t not in var:
                raise self.fail(f"variable '{t}' is not a parameter of the rule or quantified")
            return ("p", var[t])
        if t not in self.oid:
            raise self.fail(f"undefined name '{t}' (not a declared object or constant)")
        return ("c", self.oid[t])

    def formula(self, e, var: dict[str, int], nvar: list[int]):
        from hybrid.symbolic.sexpr import typed_list

        if isinstance(e, str) or not e:
            raise self.fail(f"expected a condition, found {_show(e)}")
        head = e[0]
        if not isinstance(head, str):
            raise self.fail(f"expected a condition, found {_show(e)}")
        if head == "and":
            return ("and", tuple(self.formula(a, var, nvar) for a in e[1:]))
        if head == "or":
            return ("or", tuple(self.formula(a, var, nvar) for a in e[1:]))
        if head == "not":
            if len(e) != 2:
                raise self.fail("(not ...) takes one condition")
            return negate(self.formula(e[1], var, nvar))
        if head in ("imply", "implies"):
            if len(e) != 3:
                raise self.fail("(imply A B) takes two conditions")
            return ("or", (negate(self.formula(e[1], var, nvar)), self.formula(e[2], var, nvar)))
        if head in ("exists", "forall"):
            if len(e) != 3 or not isinstance(e[1], list):
                raise self.fail(f"expected ({head} (?x - type ...) CONDITION)")
            inner = dict(var)
            vs = []
            for v, t in typed_list(e[1], self.src, 0):
                if t not in self.types:
                    raise self.fail(f"unknown type '{t}'")
                inner[v] = nvar[0]
                vs.append((nvar[0], t))
                nvar[0] += 1
            return ("any" if head == "exists" else "all", tuple(vs),
                    self.formula(e[2], inner, nvar))
        if head == "=":
            if len(e) != 3:
                raise self.fail("(= A B) takes two arguments")
            return ("eq", self.arg(e[1], var), self.arg(e[2], var), True)
        if head not in self.pid:
            raise self.fail(f"'{head}' is not a declared predicate")
        p = self.pid[head]
        if len(e) - 1 != self.arity[p]:
            raise self.fail(f"wrong arity: '{head}' takes {self.arity[p]} argument(s), "
                            f"{len(e) - 1} given")
        return ("lit", p, tuple(self.arg(a, var) for a in e[1:]), True)


def _show(e) -> str:
    if isinstance(e, str):
        return f"'{e}'"
    return "'(" + " ".join(x if isinstance(x, str) else "(...)" for x in e) + ")'"


class Instantiator:
    """Ground lifted formulas for one problem (objects, static facts, atom keys)."""

    def __init__(self, dom_of: dict[str, np.ndarray], static: list[bool],
                 static_keys: dict[int, np.ndarray], key: Callable[[int, tuple[int, ...]], int]):
        self.dom = {t: d.tolist() for t, d in dom_of.items()}
        self.static = static
        self.sets = {p: set(k.tolist()) for p, k in static_keys.items()}
        self.key = key

    def ground(self, f, env: dict[int, int]):
        k = f[0]
        if k == "lit":
            args = tuple(env[v] if kind == "p" else v for kind, v in f[2])
            key = self.key(f[1], args)
            if self.static[f[1]]:
                return (key in self.sets[f[1]]) == f[3]
            return ("l", key, f[3])
        if k == "eq":
            a = env[f[1][1]] if f[1][0] == "p" else f[1][1]
            b = env[f[2][1]] if f[2][0] == "p" else f[2][1]
            return (a == b) == f[3]
        if k == "T":
            return True
        if k == "F":
            return False
        if k in ("and", "all"):
            parts = self._children(f, env)
            out: list[Any] = []
            for c in parts:
                if c is False:
                    return False
                if c is True:
                    continue
                out.extend(c[1] if c[0] == "and" else (c,))
            return True if not out else (out[0] if len(out) == 1 else ("and", tuple(out)))
        if k in ("or", "any"):
            out = []
            for c in self._children(f, env):
                if c is True:
                    return True
                if c is False:
                    continue
                out.extend(c[1] if c[0] == "or" else (c,))
            return False if not out else (out[0] if len(out) == 1 else ("or", tuple(out)))
        raise AssertionError(k)

    def _children(self, f, env):
        if f[0] in ("and", "or"):
            for c in f[1]:
                yield self.ground(c, env)
            return
        vs, body = f[1], f[2]
        doms = []
        for _, t in vs:
            if t not in self.dom:
                raise Unsupported(f"unknown type '{t}' in a quantifier")
            doms.append(self.dom[t])
        import itertools

        for combo in itertools.product(*doms):
            e = dict(env)
            for (v, _), o in zip(vs, combo):
                e[v] = o
            yield self.ground(body, e)


def split_literals(g) -> tuple[list[int], list[int], Any]:
    """A ground formula as (positive keys, negative keys, residual or None)."""
    if g is True:
        return [], [], None
    parts = g[1] if g[0] == "and" else (g,)
    pos: list[Any] = []
    neg: list[Any] = []
    rest: list[Any] = []
    for c in parts:
        if c[0] == "l":
            (pos if c[2] else neg).append(c[1])
        else:
            rest.append(c)
    res = None if not rest else (rest[0] if len(rest) == 1 else ("and", tuple(rest)))
    return pos, neg, res


def keys_in(g, out: list[int]) -> None:
    if g is True or g is False or g is None:
        return
    if g[0] == "l":
        out.append(g[1])
    else:
        for c in g[1]:
            keys_in(c, out)


def to_ids(g, ids: Callable[[int], int]):
    if g is None or g is True or g is False:
        return g
    if g[0] == "l":
        return ("l", ids(g[1]), g[2])
    return (g[0], tuple(to_ids(c, ids) for c in g[1]))


def holds(g, b) -> bool:
    """A ground formula (atom ids) on a bool state array."""
    k = g[0]
    if k == "l":
        return bool(b[g[1]]) == g[2]
    if k == "and":
        return all(holds(c, b) for c in g[1])
    return any(holds(c, b) for c in g[1])


def dnf(g, cap: int) -> list[tuple[list[int], list[int]]] | None:
    """A ground formula as a disjunction of conjunctions of literals (keys), or None
    when that takes more than ``cap`` conjunctions."""
    if g is True:
        return [([], [])]
    if g is False:
        return []
    k = g[0]
    if k == "l":
        return [([g[1]], [])] if g[2] else [([], [g[1]])]
    if k == "or":
        out: list = []
        for c in g[1]:
            d = dnf(c, cap)
            if d is None:
                return None
            out.extend(d)
            if len(out) > cap:
                return None
        return out
    acc: list = [([], [])]
    for c in g[1]:
        d = dnf(c, cap)
        if d is None or len(acc) * len(d) > cap:
            return None
        acc = [(p1 + p2, n1 + n2) for p1, n1 in acc for p2, n2 in d]
    return acc
