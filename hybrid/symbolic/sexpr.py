"""A small s-expression reader for what unified-planning 1.3 cannot read: ``(:derived ...)``.

``parse_derived`` turns one ``(:derived (pred ?x - t ...) BODY)`` section into a
:class:`DerivedRule` whose body is a nested list of lower-cased tokens; the
grounder (``hybrid.symbolic.adl``) gives it meaning. Errors name the file, the
line and the column of the offending token.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from hybrid.errors import PDDLError

_TOKEN = re.compile(r"\(|\)|[^\s()]+")

SExpr = Any  # str | list[SExpr]


@dataclass(frozen=True)
class DerivedRule:
    pred: str
    params: tuple[tuple[str, str], ...]  # (?var, type)
    body: SExpr
    line: int
    column: int


def parse(code: str, lo: int, hi: int, src) -> tuple[SExpr, dict[int, int]]:
    """The s-expression in ``code[lo:hi]`` and, for each list's id, its offset."""
    stack: list[list] = [[]]
    where: dict[int, int] = {}
    for m in _TOKEN.finditer(code, lo, hi):
        t = m.group(0)
        if t == "(":
            lst: list = []
            where[id(lst)] = m.start()
            stack[-1].append(lst)
            stack.append(lst)
        elif t == ")":
            if len(stack) == 1:
                raise PDDLError("unmatched ')'", file=src.path, line=src.position(m.start())[0])
            stack.pop()
        else:
            stack[-1].append(t.lower())
    if len(stack) != 1 or len(stack[0]) != 1:
        line, col = src.position(lo)
        raise PDDLError("malformed (:derived ...) section", file=src.path, line=line, column=col)
    return stack[0][0], where


def typed_list(items: list, src, at: int) -> tuple[tuple[str, str], ...]:
    """``?x ?y - t ?z`` -> ((?x, t), (?y, t), (?z, object))."""
    out: list[tuple[str, str]] = []
    pending: list[str] = []
    i = 0
    while i < len(items):
        t = items[i]
        if not isinstance(t, str):
            line, col = src.position(at)
            raise PDDLError("expected a typed variable list", file=src.path, line=line, column=col)
        if t == "-":
            if i + 1 >= len(items) or not isinstance(items[i + 1], str):
                line, col = src.position(at)
                raise PDDLError("'-' without a type in a variable list", file=src.path,
                                line=line, column=col)
            out.extend((v, items[i + 1]) for v in pending)
            pending = []
            i += 2
            continue
        pending.append(t)
        i += 1
    out.extend((v, "object") for v in pending)
    return tuple(out)


def parse_derived(src, code: str, lo: int, hi: int) -> DerivedRule:
    e, _ = parse(code, lo, hi, src)
    line, col = src.position(lo)
    if len(e) != 3 or not isinstance(e[1], list) or not e[1] or not isinstance(e[1][0], str):
        raise PDDLError("expected '(:derived (PREDICATE ?x - type ...) CONDITION)'",
                        file=src.path, line=line, column=col)
    head = e[1]
    return DerivedRule(head[0], typed_list(head[1:], src, lo), e[2], line, col)
