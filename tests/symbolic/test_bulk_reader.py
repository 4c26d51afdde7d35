"""The fast path for a problem's bulk (:mod:`hybrid.symbolic.bulk`) reads the same task
as unified-planning's grammar alone, and locates what is wrong in what it reads.

Each comparison reads one problem twice in one process, ``fast=True`` and
``fast=False`` (unified-planning reads everything, the reference), and compares
unified-planning's Problems (``==``: types, objects, fluents, every initial
value, metric, goals, actions) and the grounded tasks: objects, atoms, ground
action names and their rows, the initial state, the goal and the costs.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from symbolic_corpus import ADL_CORPUS, CORPUS, PDDL, corpus_pairs

from hybrid.cli import main
from hybrid.errors import PDDLError
from hybrid.symbolic import bulk
from hybrid.symbolic.extension import parse_extension
from hybrid.symbolic.grounding import ground
from hybrid.symbolic.reader import ReadInfo, make_reader, read_problem
from hybrid.symbolic.task import Task


def _read(domain: Path, problem: Path, fast: bool):
    info = ReadInfo()
    t0 = time.process_time()
    up, dom, prob = read_problem(domain, problem, make_reader(), info, fast=fast)
    took = time.process_time() - t0
    g = ground(up, dom, prob, info.derived)
    return up, Task(g, parse_extension(dom), up, domain, problem), info, took


def _fingerprint(task: Task) -> dict:
    g = task.grounding
    return {
        "objects": list(zip(g.objects, g.obj_type)),
        "types": g.types,
        "atoms": [task.atom_name(i) for i in range(task.num_atoms)],
        "actions": [task.action_name(a) for a in range(task.num_actions)],
        "pre": (g.pre_pos.tolist(), g.pre_neg.tolist()),
        "effects": (g.add_ptr.tolist(), g.add_idx.tolist(), g.del_ptr.tolist(), g.del_idx.tolist()),
        "init": np.flatnonzero(g.init).tolist(),
        "goal": (g.goal_pos.tolist(), g.goal_neg.tolist(), g.goal_false, g.has_goal,
                 repr(g.goal_formula)),
        "costs": (g.has_costs, g.cost.tolist()),
        "features": g.features,
    }


def assert_same_task(domain: Path, problem: Path) -> float:
    """Both paths give the same Problem and task (or both refuse); returns the old
    path's CPU seconds over the new one's."""
    try:
        slow = _read(domain, problem, fast=False)
    except PDDLError:
        with pytest.raises(PDDLError):
            _read(domain, problem, fast=True)
        return 1.0
    fast = _read(domain, problem, fast=True)
    assert fast[0] == slow[0], "unified-planning's Problems differ"
    assert list(fast[0].goals) == list(slow[0].goals)
    assert dict(fast[0].explicit_initial_values) == dict(slow[0].explicit_initial_values)
    assert fast[2].warnings == slow[2].warnings
    assert _fingerprint(fast[1]) == _fingerprint(slow[1])
    return slow[3] / max(fast[3], 1e-9)


def _repo_pairs() -> list[tuple[Path, Path]]:
    return [(d / "domain.pddl", p) for d in sorted(PDDL.iterdir()) if (d / "domain.pddl").is_file()
            for p in sorted(d.glob("*.pddl")) if p.name != "domain.pddl"]


def _ids(pairs):
    return [f"{p.parent.name}/{p.name}" for _, p in pairs]


@pytest.mark.parametrize("domain,problem", _repo_pairs(), ids=_ids(_repo_pairs()))
def test_same_task_on_the_repo_problems(domain, problem):
    assert_same_task(domain, problem)


@pytest.mark.skipif(not CORPUS.is_dir(), reason="../shared/corpus/pddl absent")
@pytest.mark.parametrize("domain,problem", corpus_pairs(), ids=_ids(corpus_pairs()))
def test_same_task_on_the_corpus(domain, problem):
    assert_same_task(domain, problem)


@pytest.mark.skipif(not ADL_CORPUS.is_dir(), reason="../shared/corpus/pddl-adl absent")
@pytest.mark.parametrize("domain,problem", corpus_pairs(ADL_CORPUS),
                         ids=_ids(corpus_pairs(ADL_CORPUS)))
def test_same_task_on_the_adl_corpus(domain, problem):
    assert_same_task(domain, problem)


ROADS = """\
; generated: trucks on a ring of places, each road with a length (action costs)
(define (domain roads)
  (:requirements :typing :negative-preconditions :action-costs)
  (:types place vehicle - object truck - vehicle)
  (:predicates (road ?a ?b - place) (at ?t - vehicle ?p - place) (visited ?p - place)
               (open ?p - place))
  (:functions (total-cost) - number (len ?a ?b - place) - number)
  (:action drive
    :parameters (?t - truck ?a ?b - place)
    :precondition (and (at ?t ?a) (road ?a ?b) (open ?b))
    :effect (and (not (at ?t ?a)) (at ?t ?b) (visited ?b) (increase (total-cost) (len ?a ?b)))))
"""


def _roads_problem(n_places: int, fanout: int) -> str:
    """A ring of places, each with roads to the next ``fanout``: 2 * n * fanout + n init
    entries, in a deliberately untidy layout (tabs, comments, several per line)."""
    lines = ["(define (problem roads-gen) (:domain roads)",
             "  (:objects " + " ".join(f"p{i}" for i in range(n_places)) + " - place",
             "\tt0 t1 t2 - truck)",
             "  (:init (= (total-cost) 0) ; the cost metric's start",
             "   (not (visited p0))"]
    for i in range(n_places):
        roads = [(i, (i + k) % n_places) for k in range(1, fanout + 1)]
        lines.append("   " + " ".join(f"(road p{a} p{b})" for a, b in roads))
        lines.append("\t" + " ".join(f"(= (len p{a} p{b}) {1 + (a * b) % 7}{'.5' if b % 3 == 0 else ''})"
                                     for a, b in roads) + f"  ; place {i}")
        if i % 4:
            lines.append(f"   (open p{i})")
    lines.append("   (at t0 p0) (at t1 p1)\n   (at t2 p2))")
    goal = " ".join(f"(visited p{i})" for i in range(1, n_places, 3))
    lines.append(f"  (:goal (and {goal}\n     (not (at t0 p0))))")
    lines.append("  (:metric minimize (total-cost)))")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def roads(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("roads")
    (d / "domain.pddl").write_text(ROADS)
    (d / "big.pddl").write_text(_roads_problem(60, 17))
    return d / "domain.pddl", d / "big.pddl"


def test_same_task_on_a_generated_big_problem(roads):
    domain, problem = roads
    assert problem.read_text().count("(road ") + problem.read_text().count("(= (len ") >= 2000
    speedup = assert_same_task(domain, problem)
    # its purpose: unified-planning's grammar takes ~1.3 ms per entry, the fast path ~0.05
    assert speedup > 4, speedup
    _, task, _, _ = _read(domain, problem, fast=True)
    assert task.grounding.has_costs and sorted(set(task.grounding.cost.tolist()))[:2] == [1.0, 1.5]


def test_cut_blanks_only_what_it_takes_and_keeps_every_offset():
    code = ("(define (problem x) (:domain d)\n (:objects a b)\n (:init (p a)\n"
            "   (not (p b)) (= (total-cost) 0)\n   (= (f a) 3) (Q a\tB) (= (f b) (g a))\n"
            "   (= (f b) 2.5))\n (:goal (and (p a)\n  (not (q b a)))))\n")
    out, taken = bulk.cut(code)
    assert len(out) == len(code) and [i for i, c in enumerate(out) if c == "\n"] == \
        [i for i, c in enumerate(code) if c == "\n"]
    for kept in ("(not (p b))", "(= (total-cost) 0)", "(= (f b) (g a))", "(:goal (and"):
        assert out.index(kept) == code.index(kept)
    assert "(p a)" not in out and "(Q a" not in out and "2.5" not in out
    assert [(e.head, e.args, e.value) for e in taken.init] == [
        ("p", ("a",), None), ("f", ("a",), "3"), ("q", ("a", "b"), None), ("f", ("b",), "2.5")]
    assert [e.at for e in taken.init] == [code.index(s) for s in ("(p a)", "(= (f a)", "(Q", "(= (f b) 2")]
    assert taken.goal is not None and [(e.head, e.negated) for e in taken.goal] == [
        ("p", False), ("q", True)]


@pytest.mark.parametrize("init,goal", [
    ("(and (p a) (q a b))", "(p a)"),  # an :init of one (and ...): unified-planning unwraps it
    ("(p a) (and (q a b))", "(or (p a) (q a b))"),  # nested: left to unified-planning
    ("(p a) (q a b)", "(not (p b))"),  # a goal of one negated literal
    ("(p a)", "()"),  # an empty goal
    ("(p a)", "(and (p a) (or (p b) (q a b)))"),  # a goal the fast path does not take
])
def test_what_the_fast_path_leaves_reads_as_before(tmp_path, init, goal):
    (tmp_path / "d.pddl").write_text(
        "(define (domain d) (:requirements :strips :disjunctive-preconditions "
        ":negative-preconditions)\n (:predicates (p ?x) (q ?x ?y))\n"
        " (:action flip :parameters (?x) :precondition (p ?x) :effect (not (p ?x))))\n")
    (tmp_path / "p.pddl").write_text(f"(define (problem p) (:domain d) (:objects a b)\n"
                                     f" (:init {init})\n (:goal {goal}))\n")
    assert_same_task(tmp_path / "d.pddl", tmp_path / "p.pddl")


# --------------------------------------------------------------- located errors
BW_DOM = PDDL / "blocksworld" / "domain.pddl"
BW_PROB = PDDL / "blocksworld" / "blocks-3.pddl"

# (case, old text, new text, what the column points at in the new text, words)
BAD = [
    ("unknown-predicate", "(clear b2)", "(clearr b2)", "(clearr", ["'clearr'", "not a declared predicate"]),
    ("unknown-object", "(on b1 table)", "(on b9 table)", "b9", ["'b9'", "not a declared object"]),
    ("wrong-arity", "(on b1 table)", "(on b1)", "(on b1)", ["arity", "'on'", "2", "1 given"]),
    ("wrong-type", "(on b1 table)", "(on table b1)", "table b1", ["'table'", "'surface'", "'block'"]),
    ("value-of-a-predicate", "(clear b2)", "(= (clear b2) 1)", "(= (clear",
     ["'clear' is a predicate", "(clear b2)"]),
    ("empty-list", "(clear b2)", "()", "()", ["empty list", ":init"]),
    ("variable", "(clear b2)", "(clear ?x)", "?x", ["'?x'"]),
    ("goal-unknown-object", "(on b2 b3)))", "(on b2 b7)))", "b7", ["'b7'", "not a declared object"]),
    ("goal-unknown-predicate", "(and (on b1 b2)", "(and (onn b1 b2)", "(onn",
     ["'onn'", ":goal", "not a declared predicate"]),
]


@pytest.mark.parametrize("case,old,new,marker,words", BAD, ids=[c[0] for c in BAD])
def test_bad_entries_are_located(tmp_path, capsys, case, old, new, marker, words):
    text = BW_PROB.read_text()
    assert old in text
    bad = tmp_path / f"{case}.pddl"
    new_text = text.replace(old, new, 1)
    bad.write_text(new_text)
    assert main(["check", str(BW_DOM), str(bad)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    at = new_text.index(marker, text.index(old) if not case.startswith("goal") else
                        new_text.index("(:goal"))
    line = new_text.count("\n", 0, at) + 1
    col = at - new_text.rfind("\n", 0, at)
    assert f"{bad.name}:{line}:{col}:" in err, err
    for w in words:
        assert w in err, (w, err)


def test_a_function_written_as_an_atom_is_located(tmp_path, capsys, roads):
    domain, _ = roads
    bad = tmp_path / "p.pddl"
    bad.write_text("(define (problem r) (:domain roads) (:objects a b - place)\n"
                   " (:init (road a b)\n  (len a b))\n (:goal (visited b)))\n")
    assert main(["check", str(domain), str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad.name}:3:3:" in err and "'len' is a numeric function" in err, err


# ------------------------------------------------------- a type declared twice
STORAGE = """\
; after IPC-2006 storage: area under object, and again under surface
(define (domain storage-like)
(:requirements :typing)
(:types hoist surface place area - object
\tcontainer depot - place
\tstorearea transitarea - area
\tarea crate - surface)
(:predicates (clear ?s - storearea) (at ?h - hoist ?a - area) (on ?c - crate ?s - surface)
             (connected ?a1 ?a2 - area))
(:action move
 :parameters (?h - hoist ?from ?to - storearea)
 :precondition (and (at ?h ?from) (clear ?to) (connected ?from ?to))
 :effect (and (not (at ?h ?from)) (at ?h ?to) (not (clear ?to)) (clear ?from))))
"""
STORAGE_PROB = """\
(define (problem s1) (:domain storage-like)
(:objects h0 - hoist a1 a2 - storearea t1 - transitarea c0 - crate)
(:init (at h0 a1) (clear a2) (connected a1 a2) (connected a2 a1) (on c0 a1))
(:goal (at h0 a2)))
"""


def _write(tmp_path: Path, domain: str, problem: str = STORAGE_PROB) -> tuple[Path, Path]:
    (tmp_path / "domain.pddl").write_text(domain)
    (tmp_path / "p.pddl").write_text(problem)
    return tmp_path / "domain.pddl", tmp_path / "p.pddl"


def test_a_type_under_object_and_under_another_parent_reads_the_other(tmp_path, caplog):
    from hybrid.symbolic import load_task

    d, p = _write(tmp_path, STORAGE)
    task = load_task(d, p, warn=False)
    assert task.types["area"] == "surface" and task.types["storearea"] == "area"
    assert len(task.warnings) == 1
    w = task.warnings[0]
    assert f"{d}:7:2:" in w and "'area'" in w and "line 4" in w and "'surface'" in w, w
    # storearea objects are surfaces now: (on c0 a1) is read, and the goal reached
    assert task.holds(task.init, "(on c0 a1)")
    s = task.successor(task.init, task.action_index("(move h0 a1 a2)"))
    assert task.is_goal(s)
    assert main(["check", str(d), str(p)]) == 0
    assert "declared under 'object' (line 4) and under 'surface' (line 7)" in caplog.text


@pytest.mark.parametrize("types", [
    "area crate - surface hoist surface place area - object",  # the specific one first
    "hoist surface place - object area - object area crate - surface",  # a group left empty
    "hoist surface place - object area crate - surface area - surface",  # an exact repeat
])
def test_other_harmless_repeats_are_accepted(tmp_path, types):
    from hybrid.symbolic import load_task

    dom = STORAGE.replace(STORAGE[STORAGE.index("hoist surface place area"):
                                  STORAGE.index("(:predicates") - 2], types + "\n" +
                          "\tcontainer depot - place storearea transitarea - area")
    d, p = _write(tmp_path, dom)
    task = load_task(d, p, warn=False)
    assert task.types["area"] == "surface"
    assert len(task.warnings) == 1 and "'area'" in task.warnings[0]


def test_two_different_parents_stay_an_error(tmp_path, capsys):
    dom = STORAGE.replace("\tarea crate - surface)", "\tarea crate - surface\n\tarea - place)")
    d, p = _write(tmp_path, dom)
    assert main(["check", str(d), str(p)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert f"{d.name}:8:2:" in err and "'area'" in err and "'surface'" in err \
        and "'place'" in err, err
