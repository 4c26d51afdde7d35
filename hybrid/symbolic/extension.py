"""The movable/support extension: structured comments in the domain file.

Every PDDL tool ignores comments, so declaring the kinematic meaning of
predicates there keeps the domain readable by unified-planning and Fast
Downward (a custom ``:requirements`` flag would break them). Syntax, one per
line, anywhere in the domain file::

    ;; hybrid: support <predicate>   ; binary (?x ?y): ?x rests on ?y
    ;; hybrid: grasp <predicate>     ; unary (?x) or binary (?x ?gripper): ?x is held
    ;; hybrid: movable <predicate>   ; unary (?x): ?x's pose is free in the end space
    ;; hybrid: fixed <type>          ; objects of this type (and subtypes) never move
    ;; hybrid: objective <name>      ; the objective plugin a scene gets by default (once)
    ;; hybrid: abstract <type>       ; objects of this type (a colour, a region) have no geometry

A role may be declared several times (several support predicates, several
fixed types); ``objective`` at most once. Validation against the parsed domain
happens in :func:`validate_extension`, because it needs the predicates' arities;
the objective's name is checked where objectives are known (:func:`hybrid.load`).
Why the objective is declared here: what a domain is *for* (the tallest tower,
the highest cup) belongs to the domain, not to generic code.

Which objects need geometry (:attr:`hybrid.symbolic.task.Task.geometric_objects`):
those that can rest on something or carry something, be held or be movable, or
are of a fixed type; an object that appears in no such relation (the colours of
a sorting domain) needs none, and one of an ``abstract`` type never has any.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from hybrid.errors import PDDLError
from hybrid.symbolic.reader import SourceText

ROLES = ("support", "grasp", "movable", "fixed", "objective", "abstract")
_DECL_RE = re.compile(r"^\s*;+\s*hybrid\s*:(.*)$", re.IGNORECASE)


@dataclass(frozen=True)
class Extension:
    """The parsed declarations; empty tuples when a domain has none (classical PDDL)."""

    support: tuple[str, ...] = ()
    grasp: tuple[str, ...] = ()
    movable: tuple[str, ...] = ()
    fixed_types: tuple[str, ...] = ()
    objective: str | None = None  # the declared default objective plugin
    abstract_types: tuple[str, ...] = ()  # objects of these types have no geometry
    lines: dict[str, int] = field(default_factory=dict, compare=False)  # "role name" -> line

    @property
    def declared(self) -> bool:
        return bool(self.support or self.grasp or self.movable or self.fixed_types)


def parse_extension(src: SourceText) -> Extension:
    """Collect ``;; hybrid: ROLE NAME`` lines (syntax only)."""
    found: dict[str, list[str]] = {r: [] for r in ROLES}
    lines: dict[str, int] = {}
    for lineno, line in enumerate(src.text.splitlines(), start=1):
        m = _DECL_RE.match(line)
        if not m:
            continue
        col = line.lower().find("hybrid") + 1
        words = m.group(1).split(";")[0].split()
        if not words:
            raise PDDLError("empty hybrid declaration; expected ';; hybrid: ROLE NAME' with ROLE one of "
                            + ", ".join(ROLES), file=src.path, line=lineno, column=col)
        role = words[0].lower()
        if role not in ROLES:
            raise PDDLError(f"unknown hybrid declaration role '{words[0]}'; expected one of "
                            + ", ".join(ROLES), file=src.path, line=lineno, column=col)
        if len(words) != 2:
            what = {"fixed": "a type", "abstract": "a type", "objective": "an objective name"}.get(role, "a predicate")
            raise PDDLError(f"';; hybrid: {role}' takes exactly one name ({what}), got "
                            f"{len(words) - 1}", file=src.path, line=lineno, column=col)
        name = words[1].lower()
        if role == "objective" and found[role]:
            raise PDDLError(f"a second ';; hybrid: objective' declaration ('{name}'; the first, "
                            f"'{found[role][0]}', is on line {lines['objective ' + found[role][0]]})",
                            file=src.path, line=lineno, column=col)
        found[role].append(name)
        lines[f"{role} {name}"] = lineno
    return Extension(tuple(found["support"]), tuple(found["grasp"]), tuple(found["movable"]),
                     tuple(found["fixed"]), (found["objective"][0] if found["objective"] else None), tuple(found["abstract"]),
                     lines)


def validate_extension(ext: Extension, src: SourceText, arity: dict[str, int],
                       types: set[str]) -> None:
    """Each declared name exists with the arity its role needs, or a PDDLError at its line."""
    want = {"support": (2,), "grasp": (1, 2), "movable": (1,)}
    for role, allowed in want.items():
        for name in getattr(ext, role):
            line = ext.lines.get(f"{role} {name}")
            if name not in arity:
                raise PDDLError(f"';; hybrid: {role} {name}': no predicate '{name}' in the domain "
                                f"(predicates: {', '.join(sorted(arity))})", file=src.path, line=line)
            if arity[name] not in allowed:
                need = " or ".join(str(a) for a in allowed)
                raise PDDLError(f"';; hybrid: {role} {name}': a {role} predicate takes {need} "
                                f"argument(s), '{name}' has {arity[name]}", file=src.path, line=line)
    for role, names in (("fixed", ext.fixed_types), ("abstract", ext.abstract_types)):
        for t in names:
            if t not in types:
                raise PDDLError(f"';; hybrid: {role} {t}': no type '{t}' in the domain "
                                f"(types: {', '.join(sorted(types)) or 'none'})",
                                file=src.path, line=ext.lines.get(f"{role} {t}"))
    for t in set(ext.fixed_types) & set(ext.abstract_types):
        raise PDDLError(f"type '{t}' is declared both fixed (a thing that never moves) and abstract "
                        "(no geometry)", file=src.path, line=ext.lines.get(f"abstract {t}"))
