"""The bulk of a problem file read beside unified-planning's grammar: flat ``:init``
atoms, ``(= (f o ...) N)`` values and a goal that is a conjunction of literals.

unified-planning 1.3's pyparsing grammar costs about 1.3 ms per ``:init`` entry
(nomystery instance-10, 29,500 entries: ~100 s), while the rest of a problem is
small. :func:`cut` takes those entries out of the text unified-planning sees
(blanked, so every later offset, line and column is unchanged), and
:func:`restore` adds them through unified-planning's own API after it has read
the rest, so the Problem is the same one its reader would build (the plan
validator and Fast Downward through unified-planning still see everything).
What the fast path does not recognise (``(not ...)``, timed literals, nested
terms, ``(= (total-cost) 0)``, whose presence decides unified-planning's cost
metric) stays in the text for unified-planning to read or refuse as before.
A bad entry taken out gets a located message here: an undeclared predicate or
object, a wrong arity, an argument of the wrong type.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, NamedTuple

from hybrid.errors import PDDLError

# pyparsing's whitespace is " \t\n\r"; unified-planning's tokens are CharsNotIn("() \n\t\r")
_SKIP = re.compile(r"[ \t\n\r]*")
_ODD_SPACE = re.compile(r"[^\S \t\n\r]")  # what str.split() splits on and pyparsing does not
_ENTRY = re.compile(
    r"(?:"
    r"\([ \t\n\r]*=[ \t\n\r]*\(([^()]*)\)([^()]*)\)"  # 1, 2: (= (f o ...) VALUE)
    r"|\([ \t\n\r]*not[ \t\n\r]*\(([^()]*)\)[ \t\n\r]*\)"  # 3: (not (p o ...))
    r"|\(([^()]*)\)"  # 4: (p o ...)
    r"|(\()"  # 5: another list: left to unified-planning
    r"|(\))"  # 6: the end of the enclosing list
    r")", re.IGNORECASE)
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)$")
_PAREN = re.compile(r"[()]")
_AND = re.compile(r"\([ \t\n\r]*and(?![^ \t\n\r()])", re.IGNORECASE)
# heads unified-planning reads as operators, not as a predicate of that name
_NOT_PREDICATES = {"and", "or", "not", "imply", "=", ">=", "<=", ">", "<", "+", "-", "/", "*",
                   "always", "sometime", "sometime-before", "sometime-after", "at-most-once",
                   "oneof", "unknown", "exists", "forall"}
_COST = "total-cost"


class Entry(NamedTuple):
    """One literal taken out of the text: ``(head args...)``, its offset, and for an
    ``(= (f ...) N)`` the number, for a goal's ``(not ...)`` ``negated``."""

    head: str
    args: tuple[str, ...]
    at: int
    value: str | None = None
    negated: bool = False


@dataclass
class Bulk:
    """What :func:`cut` took out of a problem text."""

    init: list[Entry] = field(default_factory=list)
    goal: list[Entry] | None = None  # None: the goal was left to unified-planning


def _end_of_list(code: str, at: int) -> int:
    """Offset just past the list opening at ``at`` (parentheses are balanced: checked before)."""
    depth = 0
    for m in _PAREN.finditer(code, at):
        depth += 1 if m.group(0) == "(" else -1
        if depth == 0:
            return m.end()
    return len(code)


def _section(code: str, name: str) -> re.Match | None:
    """The one ``(:name`` header, or None where there is none or more than one."""
    hits = list(re.finditer(r"\([ \t\n\r]*:" + name + r"(?![^ \t\n\r()])", code, re.IGNORECASE))
    return hits[0] if len(hits) == 1 else None


def _tokens(inner: str) -> list[str] | None:
    """The tokens of a flat list, lower-cased as unified-planning reads them; None when
    the text holds whitespace that unified-planning's tokens would not split on."""
    if _ODD_SPACE.search(inner):
        return None
    return inner.lower().split()


def _flat(inner: str, at: int) -> Entry | None:
    """A flat ``(p o ...)`` the fast path reads; ``()`` too (head "", an error in restore)."""
    toks = _tokens(inner)
    if toks is None or (toks and (toks[0] in _NOT_PREDICATES or _NUMBER.match(toks[0]))):
        return None
    return Entry(toks[0], tuple(toks[1:]), at) if toks else Entry("", (), at)


def _entries(code: str, pos: int, in_goal: bool) -> tuple[list[tuple[int, int, Entry | None]], int]:
    """The entries of a list body from ``pos`` to its ``)``: (start, end, Entry or None
    for one left in the text), and the offset of the closing ``)``; -1 where the body
    holds something else (a bare token: unified-planning's error to report)."""
    out: list[tuple[int, int, Entry | None]] = []
    match = _ENTRY.match
    while True:
        lo = _skip(code, pos)
        m = match(code, lo)
        if m is None:
            return out, -1
        if m.group(6) is not None:
            return out, lo
        ent: Entry | None = None
        if m.group(5) is not None:
            end = _end_of_list(code, lo)
        else:
            end = m.end()
            if m.group(4) is not None:
                ent = _flat(m.group(4), lo)
            elif m.group(3) is not None:
                inner = _flat(m.group(3), lo)
                if inner is not None and in_goal:
                    ent = Entry(inner.head, inner.args, lo, negated=True)
            elif not in_goal:
                f = _flat(m.group(1), lo)
                val = _tokens(m.group(2))
                if f is not None and f.head != _COST and val is not None and len(val) == 1 \
                        and _NUMBER.match(val[0]):
                    ent = Entry(f.head, f.args, lo, value=val[0])
        out.append((lo, end, ent))
        pos = end


def _runs(found: list[tuple[int, int, Entry | None]]) -> list[tuple[int, int]]:
    """Consecutive taken entries as one span each (blanked at once, whitespace between)."""
    out: list[tuple[int, int]] = []
    start = -1
    for i, (lo, hi, e) in enumerate(found):
        if e is None:
            continue
        if start < 0:
            start = lo
        if i + 1 == len(found) or found[i + 1][2] is None:
            out.append((start, hi))
            start = -1
    return out


def _blanked(text: str) -> str:
    return "\n".join(" " * len(line) for line in text.split("\n"))


def _skip(code: str, pos: int) -> int:
    m = _SKIP.match(code, pos)
    return m.end() if m else pos


def cut(code: str) -> tuple[str, Bulk]:
    """``code`` (comments blanked) with the fast path's entries blanked out, and them.

    Only characters inside the entries are blanked, line breaks kept: a goal
    ``(and ...)`` becomes ``(and     )`` and a goal of one literal ``(    )``, both
    read as true by unified-planning, whose goal :func:`restore` then adds."""
    bulk = Bulk()
    spans: list[tuple[int, int]] = []  # blanked, in file order
    init = _section(code, "init")
    if init is not None:
        found, close = _entries(code, init.end(), in_goal=False)
        # unified-planning unwraps an :init of one (and ...): taking the others out would
        # change what that (and ...) means
        if close >= 0 and not any(e is None and _AND.match(code, lo) for lo, _, e in found):
            bulk.init = [e for _, _, e in found if e is not None]
            spans.extend(_runs(found))
    goal = _section(code, "goal")
    if goal is not None:
        lo = _skip(code, goal.end())
        m = _AND.match(code, lo)
        if m is not None:
            found, close = _entries(code, m.end(), in_goal=True)
            if close >= 0 and found and all(e is not None and e.head for _, _, e in found):
                bulk.goal = [e for _, _, e in found if e is not None]
                spans.append((m.end(), close))
        else:
            found, close = _entries(code, goal.end(), in_goal=True)
            if close >= 0 and len(found) == 1 and found[0][2] is not None and found[0][2].head:
                bulk.goal = [found[0][2]]
                spans.append((found[0][0] + 1, found[0][1] - 1))
    if not spans:
        return code, bulk
    pieces: list[str] = []
    pos = 0
    for lo, hi in spans:
        pieces.append(code[pos:lo])
        pieces.append(_blanked(code[lo:hi]))
        pos = hi
    pieces.append(code[pos:])
    return "".join(pieces), bulk


@dataclass
class _Names:
    """unified-planning's names of one problem and the expressions made from them once."""

    em: Any  # the problem's expression manager
    fluents: dict[str, Any]
    objects: dict[str, Any]
    obj_exp: dict[str, Any] = field(default_factory=dict)
    fits: dict[tuple[Any, Any], bool] = field(default_factory=dict)

    def compatible(self, want: Any, got: Any) -> bool:
        k = (want, got)
        ok = self.fits.get(k)
        if ok is None:
            ok = self.fits[k] = want.is_compatible(got)
        return ok


def _error(src, msg: str, at: int) -> PDDLError:
    line, col = src.position(at)
    return PDDLError(msg, file=src.path, line=line, column=col)


def _arg_offset(src, e: Entry, i: int) -> int:
    """Offset of the i-th argument of an entry, found again in the text (errors only)."""
    code = src.code
    end = _end_of_list(code, e.at)
    toks = list(re.finditer(r"[^ \t\n\r()]+", code[e.at:end]))
    skip = (2 if e.value is not None else 1) + (1 if e.negated else 0)
    k = skip + i
    return e.at + toks[k].start() if k < len(toks) else e.at


def _show(e: Entry) -> str:
    atom = "(" + " ".join((e.head, *e.args)) + ")"
    if e.value is not None:
        return f"(= {atom} {e.value})"
    return f"(not {atom})" if e.negated else atom


def _fluent_exp(names: _Names, e: Entry, src, where: str) -> Any:
    """The fluent expression of an entry, checked as unified-planning would and located."""
    f = names.fluents.get(e.head)
    if not e.head:
        raise _error(src, f"empty list '()' in {where}; expected an atom such as (p o ...)", e.at)
    if f is None:
        raise _error(src, f"cannot read {_show(e)} in {where}: '{e.head}' is not a declared "
                     "predicate or function", e.at)
    if e.value is None and not f.type.is_bool_type():
        raise _error(src, f"'{e.head}' is a numeric function, not a predicate; in {where} its "
                     f"value is given as (= ({e.head} ...) N)", e.at)
    if e.value is not None and f.type.is_bool_type():
        raise _error(src, f"'{e.head}' is a predicate, not a numeric function; write "
                     f"({' '.join((e.head, *e.args))}) in {where}", e.at)
    sig = f.signature
    if len(sig) != len(e.args):
        raise _error(src, f"wrong arity: '{e.head}' takes {len(sig)} argument(s), "
                     f"{len(e.args)} given", e.at)
    args = []
    for i, (a, p) in enumerate(zip(e.args, sig)):
        x = names.obj_exp.get(a)
        if x is None:
            o = names.objects.get(a)
            if o is None or a in names.fluents:
                what = "a predicate or function, not an object" if a in names.fluents \
                    else "not a declared object or constant"
                raise _error(src, f"undefined name '{a}' ({what})", _arg_offset(src, e, i))
            x = names.obj_exp[a] = names.em.ObjectExp(o)
        if not names.compatible(p.type, x.object().type):
            raise _error(src, f"'{a}' is of type '{x.object().type.name}' but argument {i + 1} of "
                         f"'{e.head}' is of type '{p.type.name}'", _arg_offset(src, e, i))
        args.append(x)
    return names.em.FluentExp(f, tuple(args))


def restore(problem: Any, bulk: Bulk, src) -> None:
    """Add what :func:`cut` took out to unified-planning's ``problem``, in file order;
    a bad entry is one located PDDLError."""
    if not bulk.init and bulk.goal is None:
        return
    em = problem.environment.expression_manager
    names = _Names(em, {f.name: f for f in problem.fluents},
                   {o.name: o for o in problem.all_objects})
    true = em.TRUE()
    numbers: dict[str, Any] = {}
    for e in bulk.init:
        fexp = _fluent_exp(names, e, src, ":init")
        if e.value is None:
            problem.set_initial_value(fexp, true)
            continue
        v = numbers.get(e.value)
        if v is None:
            n = Fraction(e.value)
            v = numbers[e.value] = em.Int(n.numerator) if n.denominator == 1 else em.Real(n)
        problem.set_initial_value(fexp, v)
    if bulk.goal is not None:
        lits = []
        for e in bulk.goal:
            fexp = _fluent_exp(names, e, src, ":goal")
            lits.append(em.Not(fexp) if e.negated else fexp)
        problem.add_goal(em.And(*lits))
