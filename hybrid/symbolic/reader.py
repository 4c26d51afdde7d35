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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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


def _check_consistency(dom: SourceText, prob: SourceText, warnings: list[str]) -> None:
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
        # IPC-2000's elevator-strips and others: Fast Downward accepts it, so do we
        warnings.append(_warning(dom, "the domain declares (:types ...) but ':typing' is not "
                                 "in its :requirements; read as if it were", types))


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


def _defer_configspace() -> None:
    """Start-up: unified-planning's Environment imports its engines, whose base class
    imports ``ConfigSpace`` (and so ``scipy.stats``: about 1 s of CPU) only to name
    the return type of ``Engine.get_configuration_space``. Until something else asks
    for ConfigSpace, a stand-in module answers that one name with a function that
    imports the real package when called; any other attribute, or a later import
    after the real package is loaded, gets the real thing."""
    import sys
    import types

    if "ConfigSpace" in sys.modules or "unified_planning.engines" in sys.modules:
        return

    def real():
        stub = sys.modules.get("ConfigSpace")
        if stub is not None and getattr(stub, "_hybrid_stand_in", False):
            del sys.modules["ConfigSpace"]
        import importlib

        return importlib.import_module("ConfigSpace")

    def ConfigurationSpace(*args, **kwargs):
        return real().ConfigurationSpace(*args, **kwargs)

    class _StandIn(types.ModuleType):
        _hybrid_stand_in = True

        def __getattr__(self, name: str):
            if name.startswith("__"):
                raise AttributeError(name)
            return getattr(real(), name)

    mod = _StandIn("ConfigSpace")
    mod.ConfigurationSpace = ConfigurationSpace  # type: ignore[attr-defined]
    sys.modules["ConfigSpace"] = mod
    try:
        import unified_planning.engines  # noqa: F401 - binds the stand-in's name
    finally:
        if sys.modules.get("ConfigSpace") is mod:
            del sys.modules["ConfigSpace"]  # the next 'import ConfigSpace' is the real one


def make_reader():
    """A unified-planning PDDLReader, banners silenced. The first one in a process
    costs seconds (environment and engine discovery); later ones are cheap.

    ``error_used_name = False``: a type and an object or predicate may share a name
    (``robot - robot``), as Fast Downward allows; :func:`read_problem` warns."""
    _defer_configspace()
    from unified_planning.environment import get_environment  # not .shortcuts
    from unified_planning.io import PDDLReader

    env = get_environment()
    env.credits_stream = None
    env.error_used_name = False
    return PDDLReader()


@dataclass
class ReadInfo:
    """What :func:`read_problem` found beside unified-planning's Problem."""

    warnings: list[str] = field(default_factory=list)
    derived: list[Any] = field(default_factory=list)  # hybrid.symbolic.sexpr.DerivedRule
    derived_preds: set[str] = field(default_factory=set)
    lowercased: bool = False


def _warning(src: SourceText, msg: str, loc: tuple[int, int] | None) -> str:
    return f"warning: {_error(src, msg, loc)}"


# numeric and temporal features: refused by name, at their place in the file
_DOMAIN_FEATURES = [
    (r"\(\s*:durative-action\b", "durative actions (:durative-actions)"),
    (r"\(\s*:process\b", "processes (PDDL+)"),
    (r"\(\s*:event\b", "events (PDDL+)"),
    (r"\(\s*:constraints\b", "state-trajectory constraints (:constraints)"),
    (r"\(\s*(?:<=|>=|<|>)\s", "numeric conditions (:numeric-fluents)"),
    (r"\(\s*(?:decrease|assign|scale-up|scale-down)\s", "numeric effects (:numeric-fluents)"),
    (r"\(\s*preference\s", "preferences (:preferences)"),
]
_PROBLEM_FEATURES = [
    (r"\(\s*at\s+[\d.]+\s*\(", "timed initial literals (:timed-initial-literals)"),
    (r"\(\s*:constraints\b", "state-trajectory constraints (:constraints)"),
    (r"\(\s*(?:<=|>=|<|>)\s", "numeric conditions (:numeric-fluents)"),
    (r"\(\s*preference\s", "preferences (:preferences)"),
]


def _refuse_features(dom: SourceText, prob: SourceText) -> None:
    for src, table in ((dom, _DOMAIN_FEATURES), (prob, _PROBLEM_FEATURES)):
        for pat, what in table:
            loc = src.find(pat)
            if loc is not None:
                raise _error(src, f"unsupported PDDL feature: {what}; hybrid reads classical "
                             "PDDL (STRIPS, ADL, derived predicates, action costs)", loc)
    for m in re.finditer(r"\(\s*increase\s+\(\s*([^\s()]+)", dom.code):
        if m.group(1).lower() != "total-cost":
            raise _error(dom, f"unsupported PDDL feature: numeric effect on '{m.group(1)}' "
                         "(:numeric-fluents); only (increase (total-cost) ...) is read, as "
                         "action costs", dom.position(m.start()))
    metric = re.search(r"\(\s*:metric\s+(\S+)\s*(.*?)\)\s*\)", prob.code, re.IGNORECASE | re.DOTALL)
    if metric is not None:
        m = metric
        sense, expr = m.group(1).lower(), re.sub(r"\s+", "", m.group(2).lower())
        if sense == "maximize":
            raise _error(prob, "(:metric maximize ...) is not supported: hybrid minimizes "
                         "action costs, write (:metric minimize (total-cost))",
                         prob.position(m.start()))
        if expr not in ("(total-cost", "(total-time", "total-cost", "total-time"):
            raise _error(prob, f"unsupported metric '(:metric {sense} {m.group(2).strip()})'; "
                         "only (:metric minimize (total-cost)) is read", prob.position(m.start()))


_NAME_TOKEN = re.compile(r"(?<![\w\-?])[?:]?[A-Za-z][\w\-]*")


def _case_variants(srcs: list[SourceText]) -> list[tuple[SourceText, str, str, tuple[int, int]]]:
    """Names written in two cases (``Ball`` and ``ball``): one entry per name."""
    first: dict[str, str] = {}
    out = []
    seen: set[str] = set()
    for src in srcs:
        for m in _NAME_TOKEN.finditer(src.code):
            tok = m.group(0)
            low = tok.lower()
            if low in _KEYWORDS or tok[0] == ":":
                continue
            f = first.setdefault(low, tok)
            if f != tok and low not in seen:
                seen.add(low)
                out.append((src, f, tok, src.position(m.start())))
    return out


_KEYWORDS = {"and", "or", "not", "imply", "exists", "forall", "when", "define", "domain",
             "problem", "either", "increase", "minimize", "maximize", "object", "number"}
_LOWER = str.maketrans("ABCDEFGHIJKLMNOPQRSTUVWXYZ", "abcdefghijklmnopqrstuvwxyz")


def _section_names(code: str, section: str) -> list[tuple[str, int]]:
    """Names declared in a flat section ((:types ...), (:objects ...)), '- type' excluded."""
    m = re.search(r"\(\s*:" + section + r"\b([^()]*)\)", code, re.IGNORECASE)
    if not m:
        return []
    out = []
    toks = list(re.finditer(r"[^\s()]+", m.group(1)))
    for i, t in enumerate(toks):
        if t.group(0) == "-" or (i and toks[i - 1].group(0) == "-"):
            continue
        out.append((t.group(0).lower(), m.start(1) + t.start()))
    return out


def _name_clashes(dom: SourceText, prob: SourceText) -> list[str]:
    types = {n for n, _ in _section_names(dom.code, "types")}
    out = []
    for src, sec in ((dom, "constants"), (prob, "objects")):
        for n, off in _section_names(src.code, sec):
            if n in types:
                out.append(_warning(src, f"'{n}' names both a type and an object; read as two "
                                    "different things", src.position(off)))
    pm = re.search(r"\(\s*:predicates\b", dom.code, re.IGNORECASE)
    if pm:
        for m in re.finditer(r"\(\s*([^\s()?]+)", dom.code[pm.end():pm.end() + _span(dom.code, pm.start())]):
            n = m.group(1).lower()
            if n in types:
                out.append(_warning(dom, f"'{n}' names both a type and a predicate; read as two "
                                    "different things", dom.position(pm.end() + m.start(1))))
    return out


def _span(code: str, start: int) -> int:
    """Length of the s-expression opening at ``start``."""
    depth = 0
    for i in range(start, len(code)):
        c = code[i]
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
            if depth == 0:
                return i + 1 - start
    return len(code) - start


def _blank(code: str, lo: int, hi: int) -> str:
    return code[:lo] + re.sub(r"[^\n]", " ", code[lo:hi]) + code[hi:]


_EITHER_RE = re.compile(r"\(\s*either\b[^()]*\)", re.IGNORECASE)


def _either_declarations(dom: SourceText, dcode: str) -> str:
    """``(either t1 t2)`` argument types of predicates and functions, read as
    ``object`` (same offsets): unified-planning's reader has no ``either``, and a
    declaration's types only check uses, so the widening changes no meaning
    (IPC-2002 zenotravel: ``(at ?x - (either person aircraft) ?c - city)``). In
    action parameters it would: refused there with its position."""
    for m in re.finditer(r"\(\s*:(predicates|functions)\b", dcode, re.IGNORECASE):
        lo = m.start()
        hi = lo + _span(dcode, lo)
        seg = _EITHER_RE.sub(lambda e: "object".ljust(len(e.group(0))), dcode[lo:hi])
        dcode = dcode[:lo] + seg + dcode[hi:]
    left = re.search(r"\(\s*either\b", dcode, re.IGNORECASE)
    if left:
        raise _error(dom, "unsupported PDDL feature: '(either ...)' types outside :predicates "
                     "and :functions (an action parameter of two types)",
                     dom.position(left.start()))
    return dcode


def read_problem(domain: str | Path, problem: str | Path, reader=None,
                 info: ReadInfo | None = None, fast: bool = True):
    """Parse with unified-planning's PDDLReader; return (up Problem, domain text, problem text).

    What unified-planning cannot read is handled around it: ``(:derived ...)``
    sections are cut out of the text it sees (same offsets) and parsed by
    :mod:`hybrid.symbolic.sexpr` into ``info.derived``; names written in two
    cases are lower-cased; lenient inputs are accepted with a line in
    ``info.warnings`` each. ``fast``: the problem's flat ``:init`` entries and
    conjunctive goal are read by :mod:`hybrid.symbolic.bulk` and added through
    unified-planning's API (the same Problem, without its grammar's ~1.3 ms per
    entry); ``False`` leaves all of it to unified-planning (the tests' reference)."""
    info = info if info is not None else ReadInfo()
    dom = SourceText.read(domain, "domain")
    prob = SourceText.read(problem, "problem")
    _check_consistency(dom, prob, info.warnings)
    _refuse_features(dom, prob)
    dcode, pcode = dom.code, prob.code
    variants = _case_variants([dom, prob])
    if variants:
        info.lowercased = True
        src, a, b, loc = variants[0]
        more = f" and {len(variants) - 1} more names" if len(variants) > 1 else ""
        info.warnings.append(_warning(src, f"'{b}' and '{a}'{more} differ only in case; PDDL "
                                      "names are case-insensitive, read as one name each", loc))
        dcode, pcode = dcode.translate(_LOWER), pcode.translate(_LOWER)
    info.warnings.extend(_name_clashes(dom, prob))
    if re.search(r"\(\s*:derived\b", dcode, re.IGNORECASE):
        from hybrid.symbolic.sexpr import parse_derived

        for m in list(re.finditer(r"\(\s*:derived\b", dcode, re.IGNORECASE)):
            n = _span(dcode, m.start())
            info.derived.append(parse_derived(dom, dcode, m.start(), m.start() + n))
        for m in reversed(list(re.finditer(r"\(\s*:derived\b", dcode, re.IGNORECASE))):
            dcode = _blank(dcode, m.start(), m.start() + _span(dcode, m.start()))
        info.derived_preds = {r.pred for r in info.derived}
        # unified-planning 1.3 does not know the requirement flag either
        dcode = re.sub(r":derived-predicates\b", lambda m: " " * len(m.group(0)), dcode,
                       flags=re.IGNORECASE)
    if re.search(r"\(\s*either\b", dcode, re.IGNORECASE):
        dcode = _either_declarations(dom, dcode)
    from hybrid.symbolic.typedecl import merge_duplicates

    dcode = merge_duplicates(dom, dcode, _span, info.warnings)
    reader = reader or make_reader()
    import warnings as _pywarnings

    from hybrid.symbolic import bulk as _bulk

    pcode, taken = _bulk.cut(pcode) if fast else (pcode, _bulk.Bulk())

    try:
        with _pywarnings.catch_warnings():  # our own warning lines, not unified-planning's
            _pywarnings.simplefilter("ignore")
            up_problem = reader.parse_problem_string(dcode, pcode)
    except Exception as exc:  # noqa: BLE001 - the boundary: anything the reader raises
        raise _translate(exc, dom, prob, _domain_fails(dcode)) from None
    try:
        _bulk.restore(up_problem, taken, prob)
    except PDDLError:
        raise
    except Exception as exc:  # noqa: BLE001 - unified-planning's API refusing what we checked
        raise _translate(exc, dom, prob, False) from None
    return up_problem, dom, prob
