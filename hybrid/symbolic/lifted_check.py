"""An independent check of plain-PDDL plans that unified-planning cannot represent.

unified-planning (our reader and our usual validator) has no derived predicates,
so a plan for such a domain used to be reported as "not validated". This checker
shares nothing with our reader or grounder: the files are parsed by the ``pddl``
package (a maintained parser that reads ``:derived``), and the plan is run
lifted, straight from that syntax tree -- each action's parameters bound by name,
its precondition and effects evaluated on the state by recursion over the
formula, derived predicates recomputed after every step as the least fixpoint of
their rules, stratum by stratum (stratified negation, as PDDL 2.2 requires). It
is slow by design (every rule over every typed binding of its head) and meant
for checking one plan, not for search.

Action costs are followed for ``(total-cost)``: the plan's cost is returned.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: every requirement the checker evaluates; the files' own lists are replaced by it,
#: because the ``pddl`` parser refuses a construct whose requirement a file forgot
#: to declare (common in published domains, and in problems, which seldom repeat
#: the domain's list), where planners accept it
_REQUIREMENTS = ("(:requirements :strips :typing :negative-preconditions :disjunctive-preconditions "
                 ":equality :existential-preconditions :universal-preconditions "
                 ":quantified-preconditions :conditional-effects :adl :derived-predicates "
                 ":numeric-fluents :action-costs)")

Atom = tuple[str, ...]


@dataclass(frozen=True)
class LiftedCheck:
    valid: bool
    reason: str = ""
    cost: float | None = None


def _lenient(text: str, kind: str) -> str:
    """The file's text lower-cased (PDDL is case-insensitive), comments removed and
    its requirements replaced by :data:`_REQUIREMENTS`."""
    text = re.sub(r";[^\n]*", "", text).lower()
    text = re.sub(r"\(\s*:requirements\b[^)]*\)", " ", text)
    head = r"\(\s*domain\s+[^\s()]+\s*\)" if kind == "domain" else r"\(\s*:domain\s+[^\s()]+\s*\)"
    m = re.search(head, text)
    if m is None:
        return text
    return text[:m.end()] + " " + _REQUIREMENTS + text[m.end():]


_GOAL_ACTION = "hybrid-lifted-check-goal"


def _balanced(text: str, start: int) -> int:
    """The index just past the parenthesis group opening at ``start``."""
    depth = 0
    for i in range(start, len(text)):
        c = text[i]
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
            if depth == 0:
                return i + 1
    raise ValueError("unbalanced parentheses")


def _goal_as_action(domain_text: str, problem_text: str) -> tuple[str, str]:
    """The goal moved into the domain as the precondition of an extra action.

    The ``pddl`` problem parser checks a goal's constructs against requirements it
    never reads (its own domain transformer starts empty), so a quantified goal is
    refused whatever the files declare; a domain's action precondition is parsed with
    the domain's requirements."""
    m = re.search(r"\(\s*:goal\b", problem_text)
    if m is None:
        raise ValueError("the problem has no :goal")
    end = _balanced(problem_text, m.start())
    goal = problem_text[m.end():end - 1]
    problem_text = problem_text[:m.start()] + "(:goal (and))" + problem_text[end:]
    # the goal names the problem's objects: the extra action sees them as constants
    o = re.search(r"\(\s*:objects\b", problem_text)
    if o is not None:
        objects = problem_text[o.end():_balanced(problem_text, o.start()) - 1]
        c = re.search(r"\(\s*:constants\b", domain_text)
        if c is not None:
            at = _balanced(domain_text, c.start()) - 1
            domain_text = domain_text[:at] + " " + objects + domain_text[at:]
        else:
            t = re.search(r"\(\s*:types\b", domain_text) or re.search(r"\(\s*:requirements\b", domain_text)
            at = _balanced(domain_text, t.start()) if t is not None else domain_text.index(")") + 1
            domain_text = domain_text[:at] + f" (:constants {objects})" + domain_text[at:]
    close = domain_text.rstrip().rfind(")")
    domain_text = (domain_text[:close] + f" (:action {_GOAL_ACTION} :parameters () :precondition {goal} :effect (and))"
                   + domain_text[close:])
    return domain_text, problem_text


class _World:
    """Objects by type, the domain's rules, and formula evaluation on a state."""

    def __init__(self, domain: Any, problem: Any) -> None:
        self.domain = domain
        parents: dict[str, str | None] = {str(k): (None if v is None else str(v))
                                          for k, v in domain.types.items()}
        self.objects: dict[str, set[str]] = {"object": set()}
        for c in itertools.chain(domain.constants, problem.objects):
            name = str(c.name)
            self.objects["object"].add(name)
            for t in c.type_tags or ():
                t = str(t)
                seen: set[str] = set()
                while t is not None and t not in seen:  # the type and all its ancestors
                    seen.add(t)
                    self.objects.setdefault(t, set()).add(name)
                    t = parents.get(t)  # type: ignore[assignment]
        self.rules = [(str(d.predicate.name), tuple(str(v.name) for v in d.predicate.terms),
                       tuple(d.predicate.terms), d.condition) for d in domain.derived_predicates]
        self.derived = {r[0] for r in self.rules}
        self.strata = _strata(self.rules, self.derived)
        self._compiled: dict[Any, Any] = {}  # formula -> closure (pddl's formulas hash)
        self._types: dict[tuple[str, ...], list[str]] = {}

    # -- terms and bindings

    def _typed(self, var: Any) -> Sequence[str]:
        tags = tuple(sorted(str(t) for t in (var.type_tags or ()))) or ("object",)
        out = self._types.get(tags)
        if out is None:
            objs: set[str] = set()
            for t in tags:  # (either t1 t2)
                objs |= self.objects.get(t, set())
            out = self._types[tags] = sorted(objs)
        return out

    def bindings(self, variables: Iterable[Any], env: Mapping[str, str]) -> Iterator[dict[str, str]]:
        variables = list(variables)
        names = [str(v.name) for v in variables]
        for values in itertools.product(*(self._typed(v) for v in variables)):
            b = dict(env)
            b.update(zip(names, values))
            yield b

    @staticmethod
    def term(t: Any, env: Mapping[str, str]) -> str:
        from pddl.logic.terms import Variable

        return env[str(t.name)] if isinstance(t, Variable) else str(t.name)

    # -- formulas, compiled once into closures (the checker spends its time here)

    def holds(self, f: Any, state: frozenset[Atom] | set[Atom], env: Mapping[str, str]) -> bool:
        return self.compiled(f)(state, env)

    def compiled(self, f: Any) -> Any:
        fn = self._compiled.get(f)
        if fn is None:
            fn = self._compiled[f] = self._compile(f)
        return fn

    def _compile(self, f: Any) -> Any:
        from pddl.logic.base import And, ExistsCondition, ForallCondition, Imply, Not, OneOf, Or
        from pddl.logic.predicates import EqualTo, Predicate
        from pddl.logic.terms import Variable

        def getter(t: Any) -> Any:
            name = str(t.name)
            if isinstance(t, Variable):
                return lambda env: env[name]
            return lambda env: name

        if isinstance(f, Predicate):
            pred = str(f.name)
            gets = [getter(t) for t in f.terms]
            if all(not isinstance(t, Variable) for t in f.terms):
                atom = (pred, *(str(t.name) for t in f.terms))
                return lambda state, env: atom in state
            return lambda state, env: (pred, *(g(env) for g in gets)) in state
        if isinstance(f, EqualTo):
            gl, gr = getter(f.left), getter(f.right)
            return lambda state, env: gl(env) == gr(env)
        if isinstance(f, Not):
            inner = self._compile(f.argument)
            return lambda state, env: not inner(state, env)
        if isinstance(f, (And, Or, Imply)):
            parts = [self._compile(g) for g in f.operands]
            if isinstance(f, And):
                return lambda state, env: all(p(state, env) for p in parts)
            if isinstance(f, Or):
                return lambda state, env: any(p(state, env) for p in parts)
            *ante, last = parts
            return lambda state, env: not all(p(state, env) for p in ante) or last(state, env)
        if isinstance(f, (ExistsCondition, ForallCondition)):
            body = self._compile(f.condition)
            variables = list(f.variables)
            if isinstance(f, ExistsCondition):
                return lambda state, env: any(body(state, b) for b in self.bindings(variables, env))
            return lambda state, env: all(body(state, b) for b in self.bindings(variables, env))
        if isinstance(f, OneOf):
            raise TypeError("oneof (non-deterministic effects) is not classical PDDL")
        raise TypeError(f"unsupported condition {f}")

    def close(self, base: frozenset[Atom]) -> frozenset[Atom]:
        """``base`` with every derived atom its rules imply (least fixpoint per stratum)."""
        if not self.rules:
            return base
        state = set(base)
        for stratum in self.strata:
            rules = [r for r in self.rules if r[0] in stratum]
            changed = True
            while changed:
                changed = False
                for pred, names, terms, body in rules:
                    for b in self.bindings(terms, {}):
                        atom = (pred, *(b[n] for n in names))
                        if atom not in state and self.holds(body, state, b):
                            state.add(atom)
                            changed = True
        return frozenset(state)

    # -- effects

    def effects(self, e: Any, state: frozenset[Atom], env: Mapping[str, str],
                adds: set[Atom], dels: set[Atom], incs: list[tuple[Atom, float]],
                fluents: Mapping[Atom, float]) -> None:
        from pddl.logic.base import And, Not
        from pddl.logic.effects import Forall, When
        from pddl.logic.functions import Decrease, Increase
        from pddl.logic.predicates import Predicate

        if isinstance(e, Predicate):
            adds.add((str(e.name), *(self.term(t, env) for t in e.terms)))
        elif isinstance(e, Not) and isinstance(e.argument, Predicate):
            a = e.argument
            dels.add((str(a.name), *(self.term(t, env) for t in a.terms)))
        elif isinstance(e, And):
            for g in e.operands:
                self.effects(g, state, env, adds, dels, incs, fluents)
        elif isinstance(e, When):
            if self.holds(e.condition, state, env):
                self.effects(e.effect, state, env, adds, dels, incs, fluents)
        elif isinstance(e, Forall):
            for b in self.bindings(e.variables, env):
                self.effects(e.effect, state, b, adds, dels, incs, fluents)
        elif isinstance(e, (Increase, Decrease)):
            target, amount = e.operands
            key = (str(target.name), *(self.term(t, env) for t in target.terms))
            v = self.value(amount, env, fluents)
            incs.append((key, v if isinstance(e, Increase) else -v))
        else:
            raise TypeError(f"unsupported effect {e}")

    def value(self, x: Any, env: Mapping[str, str], fluents: Mapping[Atom, float]) -> float:
        from pddl.logic.functions import Divide, Minus, NumericFunction, NumericValue, Plus, Times

        if isinstance(x, NumericValue):
            return float(x.value)
        if isinstance(x, NumericFunction):
            key = (str(x.name), *(self.term(t, env) for t in x.terms))
            if key not in fluents:
                raise ValueError(f"numeric fluent ({' '.join(key)}) has no value")
            return fluents[key]
        ops = [self.value(o, env, fluents) for o in x.operands]
        if isinstance(x, Plus):
            return float(sum(ops))
        if isinstance(x, Times):
            out = 1.0
            for o in ops:
                out *= o
            return out
        if isinstance(x, Minus):
            return ops[0] - sum(ops[1:]) if len(ops) > 1 else -ops[0]
        if isinstance(x, Divide):
            return ops[0] / ops[1]
        raise ValueError(f"unsupported numeric expression {x}")


def _polar(f: Any, positive: bool) -> Iterator[tuple[str, bool]]:
    """(predicate, occurs positively) for every atom of a condition."""
    from pddl.logic.base import BinaryOp, Imply, Not, QuantifiedCondition
    from pddl.logic.predicates import Predicate

    if isinstance(f, Predicate):
        yield str(f.name), positive
    elif isinstance(f, Not):
        yield from _polar(f.argument, not positive)
    elif isinstance(f, Imply):
        *ante, last = f.operands
        for g in ante:
            yield from _polar(g, not positive)
        yield from _polar(last, positive)
    elif isinstance(f, BinaryOp):
        for g in f.operands:
            yield from _polar(g, positive)
    elif isinstance(f, QuantifiedCondition):
        yield from _polar(f.condition, positive)


def _strata(rules: Sequence[tuple[str, Any, Any, Any]], derived: set[str]) -> list[set[str]]:
    """Derived predicates in evaluation order: q before p when p's rule uses q
    negatively (same stratum allowed when positively). Unstratifiable rules (a
    negative cycle) are not PDDL 2.2 and are refused."""
    level = {p: 0 for p in derived}
    for _ in range(len(derived) + 1):
        changed = False
        for head, _names, _terms, body in rules:
            for q, pos in _polar(body, True):
                if q not in derived:
                    continue
                need = level[q] + (0 if pos else 1)
                if level[head] < need:
                    level[head] = need
                    changed = True
        if not changed:
            break
    else:
        raise ValueError("derived predicates with negation through recursion (not stratifiable)")
    return [{p for p, lv in level.items() if lv == k} for k in range(max(level.values(), default=-1) + 1)]


def _parse_step(step: str) -> tuple[str, list[str]]:
    inner = step.strip().lower()
    if inner.startswith("(") and inner.endswith(")"):
        inner = inner[1:-1]
    head, *args = inner.split()
    return head, args


def parse(domain_path: str | Path, problem_path: str | Path) -> tuple[Any, Any, Any]:
    """(domain, problem, goal) as the ``pddl`` package parses the files, read
    leniently (:func:`_lenient`), the goal by way of :func:`_goal_as_action`."""
    from pddl.parser.domain import DomainParser
    from pddl.parser.problem import ProblemParser

    dtext, ptext = _goal_as_action(_lenient(Path(domain_path).read_text(), "domain"),
                                   _lenient(Path(problem_path).read_text(), "problem"))
    domain = DomainParser()(dtext)
    goal = next(a.precondition for a in domain.actions if str(a.name) == _GOAL_ACTION)
    return domain, ProblemParser()(ptext), goal


def verdict(domain_path: str | Path, problem_path: str | Path, plan: Sequence[str]) -> tuple[bool, str]:
    """(valid, why not) for a report: a problem this checker cannot read is a plan
    it did not accept, said as such rather than raised."""
    try:
        r = check_plan(domain_path, problem_path, plan)
    except Exception as exc:  # noqa: BLE001 -- the pddl parser raises lark and its own errors
        return False, f"the lifted plan check could not read the problem: {exc}"
    return r.valid, r.reason


def check_plan(domain_path: str | Path, problem_path: str | Path, plan: Sequence[str]) -> LiftedCheck:
    """Run ``plan`` (action strings such as ``"(pick-up b1)"``) from the problem's
    initial state; valid when every step is applicable and the goal holds at the end."""
    from pddl.logic.functions import EqualTo as NumEqualTo
    from pddl.logic.predicates import Predicate
    domain, problem, goal = parse(domain_path, problem_path)
    actions = {str(a.name): a for a in domain.actions if str(a.name) != _GOAL_ACTION}
    w = _World(domain, problem)
    base: set[Atom] = set()
    fluents: dict[Atom, float] = {}
    for fact in problem.init:
        if isinstance(fact, Predicate):
            base.add((str(fact.name), *(str(t.name) for t in fact.terms)))
        elif isinstance(fact, NumEqualTo):
            f, v = fact.operands
            fluents[(str(f.name), *(str(t.name) for t in f.terms))] = float(v.value)
    costs = ("total-cost",) in fluents
    state = w.close(frozenset(base))
    for k, step in enumerate(plan):
        head, args = _parse_step(step)
        act = actions.get(head)
        if act is None:
            return LiftedCheck(False, f"step {k}: no action {head!r} in the domain")
        params = list(act.parameters)
        if len(params) != len(args):
            return LiftedCheck(False, f"step {k} {step}: {len(args)} arguments for {len(params)} parameters")
        env: dict[str, str] = {}
        for v, x in zip(params, args):
            if x not in w._typed(v):
                return LiftedCheck(False, f"step {k} {step}: {x!r} is not of the type of ?{v.name}")
            env[str(v.name)] = x
        if act.precondition is not None and not w.holds(act.precondition, state, env):
            return LiftedCheck(False, f"step {k} {step}: precondition does not hold")
        adds: set[Atom] = set()
        dels: set[Atom] = set()
        incs: list[tuple[Atom, float]] = []
        if act.effect is not None:
            w.effects(act.effect, state, env, adds, dels, incs, fluents)
        if any(a[0] in w.derived for a in adds | dels):
            return LiftedCheck(False, f"step {k} {step}: an effect on a derived predicate")
        for key, dv in incs:
            fluents[key] = fluents.get(key, 0.0) + dv
        state = w.close(frozenset({a for a in state if a[0] not in w.derived} - dels | adds))
    if goal is not None and not w.holds(goal, state, {}):
        return LiftedCheck(False, "the goal does not hold after the last step",
                           fluents.get(("total-cost",)) if costs else None)
    return LiftedCheck(True, "", fluents.get(("total-cost",)) if costs else float(len(plan)))
