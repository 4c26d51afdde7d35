"""A type declared twice in ``(:types ...)``, read as Fast Downward reads it.

IPC-2006 storage declares ``hoist surface place area - object`` and later
``area crate - surface``. unified-planning 1.3 refuses any repeated type ("Type
area is declared more than once"); Fast Downward keeps the more specific
declaration, ``object`` being every type's root anyway. So do we, with one
warning line per such type: the declarations under ``object`` (or under no
parent, which means ``object``) and exact repeats are blanked out of the text
unified-planning sees (same offsets). Two different parents other than
``object`` would make two different hierarchies: that stays a located error.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from hybrid.errors import PDDLError

_TOKEN = re.compile(r"[^ \t\n\r()]+")
_HEADER = re.compile(r"\(\s*:types(?![^\s()])", re.IGNORECASE)


@dataclass(frozen=True)
class _Decl:
    name: str  # lower-cased, as unified-planning reads it
    at: int  # offset of the name
    size: int  # its length in the text
    parent: str  # lower-cased; "object" where none is given
    group: int  # index of its "a b - parent" group


def _declarations(code: str, lo: int, hi: int) -> tuple[list[_Decl], list[tuple[int, int]]] | None:
    """The section's declarations and, per group, the span of its "- parent" (or (-1, -1));
    None where the section holds anything but names and dashes (an ``(either ...)``)."""
    body_lo = _HEADER.match(code, lo)
    assert body_lo is not None
    if "(" in code[body_lo.end():hi - 1]:
        return None
    toks = [(m.group(0), m.start()) for m in _TOKEN.finditer(code, body_lo.end(), hi - 1)]
    decls: list[_Decl] = []
    parents: list[tuple[int, int]] = []
    pending: list[tuple[str, int]] = []
    i = 0
    while i < len(toks):
        tok, at = toks[i]
        if tok == "-" and i + 1 < len(toks):
            parent, pat = toks[i + 1]
            g = len(parents)
            decls.extend(_Decl(n.lower(), a, len(n), parent.lower(), g) for n, a in pending)
            parents.append((at, pat + len(parent)))
            pending = []
            i += 2
            continue
        pending.append((tok, at))
        i += 1
    g = len(parents)
    decls.extend(_Decl(n.lower(), a, len(n), "object", g) for n, a in pending)
    parents.append((-1, -1))
    return decls, parents


def _blank(code: str, spans: list[tuple[int, int]]) -> str:
    pieces, pos = [], 0
    for lo, hi in sorted(spans):
        pieces.append(code[pos:lo])
        pieces.append(" " * (hi - lo))
        pos = hi
    pieces.append(code[pos:])
    return "".join(pieces)


def merge_duplicates(dom, code: str, span: Callable[[str, int], int], warnings: list[str]) -> str:
    """``code`` (the domain, comments blanked) with repeated type declarations resolved;
    ``dom`` locates messages (its ``path`` and ``position``), ``span(code, at)`` is the
    length of the list opening at ``at``."""
    m = _HEADER.search(code)
    if m is None:
        return code
    found = _declarations(code, m.start(), m.start() + span(code, m.start()))
    if found is None:
        return code
    decls, parents = found
    by_name: dict[str, list[_Decl]] = {}
    for d in decls:
        if d.name != "object":
            by_name.setdefault(d.name, []).append(d)
    drop: list[_Decl] = []
    for name, ds in by_name.items():
        if len(ds) < 2:
            continue
        specific = [d for d in ds if d.parent != "object"]
        other = next((d for d in specific if d.parent != specific[0].parent), None)
        if other is not None:
            line, col = dom.position(other.at)
            first = dom.position(specific[0].at)[0]
            raise PDDLError(f"type '{name}' is declared under '{specific[0].parent}' (line "
                            f"{first}) and again under '{other.parent}'; a type has one parent",
                            file=dom.path, line=line, column=col)
        keep = specific[0] if specific else ds[0]
        drop.extend(d for d in ds if d is not keep)
        again = next(d for d in ds if d is not ds[0])
        line, col = dom.position(again.at)
        where = " and ".join(f"under '{d.parent}' (line {dom.position(d.at)[0]})" for d in ds)
        warnings.append(f"warning: {dom.path}:{line}:{col}: type '{name}' is declared {where}; "
                        f"read as a subtype of '{keep.parent}', its most specific declaration")
    if not drop:
        return code
    spans = [(d.at, d.at + d.size) for d in drop]
    gone = {id(d) for d in drop}
    for g, (plo, phi) in enumerate(parents):
        if plo >= 0 and all(id(d) in gone for d in decls if d.group == g):
            spans.append((plo, phi))  # "- parent" with no name left before it
    return _blank(code, spans)
