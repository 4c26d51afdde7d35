"""Reading PDDL through unified-planning, with every failure turned into a PDDLError.

unified-planning's reader raises whatever its layers raise — pyparsing's
``ParseException`` (with a line and column but no file), ``SyntaxError`` (with a
location in the message text), a bare ``KeyError`` for an unknown type in
``:objects``, ``UPTypeError``... A user must see one message naming the file,
the line and what is wrong, so this module is the only place that calls the
reader and it translates at the boundary. Where unified-planning gives no
location we search the offending token in the file text ourselves.

It also checks what the reader accepts silently: a problem naming another
domain, and ``:types`` without ``:typing``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from hybrid.errors import PDDLError

_LOC_RE = re.compile(r"line:?\s*(\d+),\s*col:?\s*(\d+)")
_DOMAIN_SECTIONS = {
    "requirements", "types", "constants", "predicates", "functions", "action",
    "durative-action", "derived", "constraints", "process", "event",
}
_PROBLEM_SECTIONS = {"domain", "objects", "init", "goal", "metric", "requirements", "constraints"}


MAX_PDDL_BYTES = 16 * 2**20  # unified-planning's parser would take hours on much larger files


@dataclass(frozen=True)
class SourceText:
    """A PDDL file's text with comments blanked out (same offsets), for locating tokens."""

    path: Path
    text: str
    code: str  # comments replaced by spaces, so offsets and lines are preserved

    @classmethod
    def read(cls, path: str | Path, role: str) -> SourceText:
        p = Path(path)
        try:
            size = p.stat().st_size
            if size > MAX_PDDL_BYTES and p.is_file():
                raise PDDLError(f"{role} file is {size / 2**20:.1f} MiB; PDDL files over "
                                f"{MAX_PDDL_BYTES // 2**20} MiB are refused (a 100-object tower "
                                "problem is about 0.1 MiB)", file=p)
            raw = p.read_bytes()
        except FileNotFoundError:
            raise PDDLError(f"{role} file not found", file=p) from None
        except IsADirectoryError:
            raise PDDLError(f"{role} path is a directory, expected a PDDL file", file=p) from None
        except OSError as exc:
            raise PDDLError(f"cannot read {role} file: {exc.strerror or exc}", file=p) from None
        nul = raw.find(b"\x00")
        if nul >= 0:
            raise PDDLError(f"{role} file is binary (a NUL byte), not PDDL text", file=p,
                            line=raw[:nul].count(b"\n") + 1)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw[: exc.start].count(b"\n") + 1
            raise PDDLError(f"{role} file is not UTF-8 text", file=p, line=line) from None
        if not text.strip():
            raise PDDLError(f"{role} file is empty", file=p, line=1, column=1)
        code = re.sub(r";[^\n]*", lambda m: " " * len(m.group(0)), text)
        return cls(p, text, code)

    def position(self, offset: int) -> tuple[int, int]:
        """(line, column), both 1-based, of a character offset."""
        line = self.text.count("\n", 0, offset) + 1
        col = offset - (self.text.rfind("\n", 0, offset) + 1) + 1
        return line, col

    def find(self, pattern: str, start: int = 0) -> tuple[int, int] | None:
        """Location of the first match of a regex (case-insensitive) outside comments."""
        m = re.compile(pattern, re.IGNORECASE).search(self.code, start)
        return self.position(m.start()) if m else None

    def find_token(self, token: str, after: str | None = None) -> tuple[int, int] | None:
        """Location of a whole PDDL token, optionally searched after a section header."""
        start = 0
        if after is not None:
            m = re.compile(after, re.IGNORECASE).search(self.code)
            if m:
                start = m.end()
        return self.find(r"(?<![\w\-?])" + re.escape(token) + r"(?![\w\-])", start)


def _error(src: SourceText, msg: str, loc: tuple[int, int] | None) -> PDDLError:
    return PDDLError(msg, file=src.path, line=loc[0] if loc else None, column=loc[1] if loc else None)


def _check_sections(src: SourceText, allowed: set[str], role: str) -> None:
    """A misspelled section keyword: pyparsing only says "Expected ')'" somewhere near."""
    for m in re.finditer(r"\(\s*:([\w\-]+)", src.code):
        word = m.group(1).lower()
        if word not in allowed:
            # keywords inside a section (e.g. ":parameters") are not sections
            if word in {"parameters", "precondition", "effect", "duration", "condition", "vars"}:
                continue
            raise _error(src, f"unknown {role} section '(:{m.group(1)}'; expected one of "
                         + ", ".join(f":{w}" for w in sorted(allowed)), src.position(m.start()))


def _head(code: str, at: int) -> str:
    """The opening of an s-expression, e.g. "(:action pick", for messages."""
    m = re.match(r"\(\s*:?[^\s()]*(?:\s+[^\s()]+)?", code[at:])
    return m.group(0) if m else code[at:at + 20]


def _check_parens(src: SourceText, sections: set[str]) -> None:
    """Unbalanced parentheses, located where a person would fix them.

    pyparsing reports a missing ')' at the end of the file; we report the
    section that is still open when the next section keyword starts."""
    stack: list[int] = []
    code = src.code
    last_section = -1
    for m in re.finditer(r"[()]", code):
        i = m.start()
        if code[i] == "(":
            kw = re.match(r"\(\s*:([\w\-]+)", code[i:i + 40])
            if kw and kw.group(1).lower() in sections and len(stack) > 1:
                opened = stack[1]
                head, nxt = _head(code, opened), _head(code, i)
                line, _ = src.position(i)
                raise _error(src, f"missing ')': '{head}' is not closed before '{nxt}' "
                             f"on line {line}", src.position(opened))
            if len(stack) == 1:
                last_section = i
            stack.append(i)
        else:
            if not stack:
                raise _error(src, "unmatched ')'", src.position(i))
            stack.pop()
    if stack:
        opened = stack[1] if len(stack) > 1 else stack[0]
        head = _head(code, opened)
        hint = ""
        if len(stack) == 1 and last_section >= 0:
            hint = (f" (a ')' is missing in the last section, '{_head(code, last_section)}' "
                    f"at line {src.position(last_section)[0]}, or at the end)")
        raise _error(src, f"missing ')': '{head}' is never closed{hint}", src.position(opened))


_ACTION_KEYWORDS = {"parameters", "precondition", "effect", "duration", "condition", "vars"}
_REQUIREMENTS = {
    "strips", "typing", "negative-preconditions", "disjunctive-preconditions", "equality",
    "existential-preconditions", "universal-preconditions", "quantified-preconditions",
    "conditional-effects", "fluents", "numeric-fluents", "object-fluents", "adl",
    "durative-actions", "duration-inequalities", "continuous-effects", "derived-predicates",
    "timed-initial-literals", "preferences", "constraints", "action-costs",
    "hierarchy", "method-preconditions",
}


def _check_keywords(src: SourceText) -> None:
    """Misspelled bare keywords (':precondtion') and requirement flags: unified-planning
    reports "Expected ')'" for the first and fails obscurely on the second."""
    req = re.search(r"\(\s*:requirements([^)]*)\)", src.code, re.IGNORECASE)
    span = req.span(1) if req else (-1, -1)
    for m in re.finditer(r"(?<![\w\-(])\s*:([\w\-]+)", src.code):
        i = m.start(1) - 1
        word = m.group(1).lower()
        if span[0] <= i < span[1]:
            if word not in _REQUIREMENTS:
                raise _error(src, f"unknown requirement ':{m.group(1)}' (hybrid's extension is "
                             "declared in ';; hybrid:' comments, not in :requirements)",
                             src.position(i))
        elif src.code[i - 1:i] != "(" and word not in _ACTION_KEYWORDS:
            raise _error(src, f"unknown keyword ':{m.group(1)}'; expected one of "
                         + ", ".join(f":{w}" for w in sorted(_ACTION_KEYWORDS - {"vars"})),
                         src.position(i))


def _check_header(src: SourceText, kind: str) -> str:
    m = re.search(r"\(\s*define\s*\(\s*(domain|problem)\s+([^\s()]+)", src.code, re.IGNORECASE)
    if not m:
        raise _error(src, f"expected '(define ({kind} NAME) ...)' at the start of the {kind} file",
                     src.find(r"\S"))
    if m.group(1).lower() != kind:
        raise _error(src, f"this is a {m.group(1).lower()} file, expected a {kind} file",
                     src.position(m.start(1)))
    return m.group(2)


def _check_consistency(dom: SourceText, prob: SourceText) -> None:
    _check_parens(dom, _DOMAIN_SECTIONS)
    _check_parens(prob, _PROBLEM_SECTIONS)
    dname = _check_header(dom, "domain")
    _check_header(prob, "problem")
    _check_sections(dom, _DOMAIN_SECTIONS, "domain")
    _check_keywords(dom)
    _check_sections(prob, _PROBLEM_SECTIONS, "problem")
    m = re.search(r"\(\s*:domain\s+([^\s()]+)", prob.code, re.IGNORECASE)
    if m is None:
        raise _error(prob, "problem has no '(:domain NAME)' section", prob.find(r"\(\s*define"))
    if m.group(1).lower() != dname.lower():
        raise _error(prob, f"problem is for domain '{m.group(1)}' but the domain file defines "
                     f"'{dname}' ({dom.path})", prob.position(m.start(1)))
    req = re.search(r"\(\s*:requirements([^)]*)\)", dom.code, re.IGNORECASE)
    flags = set(req.group(1).lower().split()) if req else set()
    types = dom.find(r"\(\s*:types\b")
    if types is not None and not flags & {":typing", ":adl"}:
        raise _error(dom, "the domain declares (:types ...) but ':typing' is not in its "
                     ":requirements", types)


def _is_parse_exception(exc: Exception) -> bool:
    try:
        from pyparsing import ParseBaseException
    except ImportError:  # pragma: no cover - pyparsing comes with unified-planning
        return type(exc).__name__.startswith("Parse")
    return isinstance(exc, ParseBaseException)


def _translate(exc: Exception, dom: SourceText, prob: SourceText, in_domain: bool) -> PDDLError:
    """One PDDLError from whatever unified-planning raised."""
    src = dom if in_domain else prob
    if _is_parse_exception(exc):
        line, col = getattr(exc, "lineno", None), getattr(exc, "col", None)
        msg = str(getattr(exc, "msg", exc))
        found = re.search(r"found (.*?)\s*\(at char", str(exc))
        what = f"syntax error: {msg}" + (f", found {found.group(1)}" if found and "found" not in msg else "")
        if "end of text" in str(exc):
            what = "syntax error: unbalanced parentheses, the file ends before a ')' closes '(define'"
        return PDDLError(what, file=src.path, line=line, column=col)
    text = str(exc.args[0]) if exc.args else str(exc)
    if isinstance(exc, KeyError):
        token = text.strip("'\"")
        loc = src.find(r"-\s*" + re.escape(token) + r"(?![\w\-])")
        section = ":objects" if not in_domain else "the domain"
        return _error(src, f"unknown type '{token}' in {section}", loc)
    m = _LOC_RE.search(text)
    loc = (int(m.group(1)), int(m.group(2))) if m else None
    dup = re.match(r"Name (\S+) already defined", text)
    if dup:
        name = dup.group(1)
        pat = re.compile(r"(?<![\w\-?])" + re.escape(name) + r"(?![\w\-])", re.IGNORECASE)
        hits = [h.start() for h in pat.finditer(src.code)]
        where = src.position(hits[1]) if len(hits) > 1 else (src.position(hits[0]) if hits else None)
        return _error(src, f"'{name}' is defined twice (objects, constants and types share "
                      "one namespace in unified-planning)", where)
    msg = text.split("\n")[0]
    inner = re.match(r"\w+\('(.*)'\)$", msg)
    if inner:
        msg = inner.group(1)
    msg = re.sub(r"\s*found at line.*$", "", msg)
    ar = re.match(r"In FluentExp, fluent: (\S+) has arity (\d+) but (\d+) parameters were passed", msg)
    if ar:
        msg = f"wrong arity: '{ar.group(1)}' takes {ar.group(2)} argument(s), {ar.group(3)} given"
    inv = re.match(r"Found invalid expression: (\S+?)\.? From line.*$", msg)
    if inv:
        msg = f"undefined name '{inv.group(1)}' (not a declared object or constant)"
    un = re.match(r"Undefined name found: (\S+?)\.?$", msg)
    if un:
        msg = f"undefined name '{un.group(1)}' (not a parameter of the action, an object or a constant)"
    ut = re.match(r"Undefined parameter's type: (\S+?)\.?$", msg)
    if ut:
        msg = f"unknown type '{ut.group(1)}' in action parameters"
    nh = re.match(r"Not able to handle: (\(.*\))", msg)
    if nh:
        head = nh.group(1).strip("()").split()[0] if nh.group(1).strip("()").split() else ""
        msg = f"cannot read {nh.group(1)}: '{head}' is not a declared predicate or function (or the expression is unsupported)"
    elif loc is None:
        tok = re.search(r"'([^']+)'", msg) or re.search(r":\s*([\w\-]+)\.?$", msg)
        if tok:
            loc = src.find_token(tok.group(1))
    return _error(src, msg.rstrip("."), loc)


def _domain_fails(domain_text: str) -> bool:
    """Which file is wrong? The domain alone parses iff the error is in the problem."""
    from unified_planning.io import PDDLReader

    try:
        PDDLReader().parse_problem_string(domain_text, None)
    except Exception:  # noqa: BLE001 - any failure means the domain is at fault
        return True
    return False


def make_reader():
    """A unified-planning PDDLReader, banners silenced. The first one in a process
    costs seconds (environment and engine discovery); later ones are cheap."""
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import get_environment

    get_environment().credits_stream = None
    return PDDLReader()


def read_problem(domain: str | Path, problem: str | Path, reader=None):
    """Parse with unified-planning's PDDLReader; return (up Problem, domain text, problem text)."""
    dom = SourceText.read(domain, "domain")
    prob = SourceText.read(problem, "problem")
    _check_consistency(dom, prob)
    reader = reader or make_reader()
    try:
        up_problem = reader.parse_problem_string(dom.text, prob.text)
    except Exception as exc:  # noqa: BLE001 - the boundary: anything the reader raises
        raise _translate(exc, dom, prob, _domain_fails(dom.text)) from None
    return up_problem, dom, prob
