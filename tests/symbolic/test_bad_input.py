"""Malformed PDDL ends in one message naming the file, the line (and column) and what
is wrong; exit code 2; never a traceback.

Every case runs the command line's entry point ``hybrid.cli.main(["check", ...])``
(the exact code path of the console script: any exception other than the
user-error type would escape and fail the test), and a subprocess runs the real
``hybrid check`` for one case of each file kind to prove no traceback reaches
the terminal. (A subprocess per case costs ~1 s of unified-planning import.)
The bad files are made from the bundled blocksworld by one textual edit, and
the expected line is where that edit is, so no position is hard-coded.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from symbolic_corpus import PDDL, run_check

from hybrid.cli import main

DOM = PDDL / "blocksworld" / "domain.pddl"
PROB = PDDL / "blocksworld" / "blocks-3.pddl"


def _line_of(text: str, needle: str) -> int:
    i = text.index(needle)
    return text.count("\n", 0, i) + 1


# (case id, which file is edited, old text, new text, line-marker in the new text, words)
CASES = [
    ("missing-paren-end", "domain", "(not (clear ?y))))\n)", "(not (clear ?y))))\n",
     "(define", ["missing ')'", "(define"]),
    ("missing-paren-mid", "domain",
     "(not (clear ?x)) (not (on ?x ?y))))", "(not (clear ?x)) (not (on ?x ?y)))",
     "(:action unstack", ["missing ')'", "(:action unstack", "(:action place"]),
    ("misspelled-section", "domain", "(:predicates", "(:predicats", "(:predicats",
     ["unknown domain section", ":predicats"]),
    ("misspelled-problem-section", "problem", "(:init", "(:inti", "(:inti",
     ["unknown problem section", ":inti"]),
    ("undefined-predicate-precondition", "domain",
     "(and (handempty) (clear ?x) (on ?x ?t))", "(and (handempty) (clearr ?x) (on ?x ?t))",
     "(clearr ?x)", ["clearr", "not a declared predicate"]),
    ("undefined-predicate-init", "problem", "(clear b2)", "(clearr b2)", "(clearr b2)",
     ["clearr", "not a declared predicate"]),
    ("wrong-arity-precondition", "domain", "(and (holding ?x) (clear ?y)",
     "(and (holding ?x ?y) (clear ?y)", "(holding ?x ?y)", ["arity", "holding", "1", "2"]),
    ("wrong-arity-init", "problem", "(on b1 table)", "(on b1)", "(on b1)",
     ["arity", "'on'", "2", "1"]),
    ("unknown-type-parameters", "domain", ":parameters (?x - block ?y - block)",
     ":parameters (?x - blok ?y - block)", "?x - blok", ["unknown type", "blok"]),
    ("unknown-type-objects", "problem", "b1 b2 b3 - block", "b1 b2 b3 - blok", "- blok",
     ["unknown type", "blok", ":objects"]),
    ("unknown-object-init", "problem", "(on b1 table)", "(on b9 table)", "(on b9",
     ["b9"]),
    ("problem-for-another-domain", "problem", "(:domain blocksworld)", "(:domain tower)",
     "(:domain tower)", ["tower", "blocksworld"]),
    ("misspelled-action-keyword", "domain", ":precondition (and (handempty) (clear ?x) (on ?x ?t))",
     ":precondtion (and (handempty) (clear ?x) (on ?x ?t))", ":precondtion",
     ["unknown keyword", ":precondtion"]),
    ("unknown-requirement", "domain", ":negative-preconditions", ":hybrid-kinematics",
     ":hybrid-kinematics", ["unknown requirement", ":hybrid-kinematics"]),
    ("duplicate-object", "problem", "b1 b2 b3 - block", "b1 b2 b3 b1 - block", "b1 - block",
     ["'b1'", "twice"]),
    ("missing-paren-goal", "problem", "(on b2 b3)))", "(on b2 b3))", "(define",
     ["missing ')'", "(:goal"]),
    ("durative-action", "domain", "(:action pick", "(:durative-action pick",
     "(:durative-action pick", ["unsupported PDDL feature", "durative actions"]),
    ("numeric-condition", "domain", "(and (handempty) (clear ?x) (on ?x ?t))",
     "(and (handempty) (> (weight ?x) 2) (on ?x ?t))", "(> (weight", ["numeric conditions"]),
    ("numeric-effect", "domain", "(not (clear ?y))))\n)", "(not (clear ?y)) (increase (load) 1)))\n)",
     "(increase (load)", ["numeric effect", "'load'"]),
    ("metric-maximize", "problem", "(:goal", "(:metric maximize (total-cost)) (:goal",
     "(:metric maximize", ["maximize", "not supported"]),
]


def _make(tmp_path: Path, case, which, old, new):
    src = DOM if which == "domain" else PROB
    text = src.read_text()
    assert old in text, "the test's edit no longer applies to the bundled file"
    bad = tmp_path / f"{case}.pddl"
    bad.write_text(text.replace(old, new, 1))
    return bad, ((bad, PROB) if which == "domain" else (DOM, bad))


def _assert_message(err: str, bad: Path, marker: str, words: list[str]) -> None:
    assert len(err.strip().splitlines()) == 1, err
    line = _line_of(bad.read_text(), marker)
    assert f"{bad.name}:{line}" in err, err
    for w in words:
        assert w in err, (w, err)


@pytest.mark.parametrize("case,which,old,new,marker,words", CASES, ids=[c[0] for c in CASES])
def test_bad_pddl(tmp_path: Path, capsys, case, which, old, new, marker, words):
    bad, args = _make(tmp_path, case, which, old, new)
    rc = main(["check", *map(str, args)])
    err = capsys.readouterr().err
    assert rc == 2, err
    _assert_message(err, bad, marker, words)


@pytest.mark.parametrize("case", ["missing-paren-mid", "unknown-type-objects"])
def test_bad_pddl_subprocess(tmp_path: Path, case):
    _, which, old, new, marker, words = next(c for c in CASES if c[0] == case)
    bad, args = _make(tmp_path, case, which, old, new)
    r = run_check(*args)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "Traceback" not in r.stderr
    _assert_message(r.stderr, bad, marker, words)


def test_missing_file(tmp_path):
    r = run_check(tmp_path / "nope.pddl", PROB)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "nope.pddl" in r.stderr and "not found" in r.stderr


def test_empty_problem_file(tmp_path, capsys):
    empty = tmp_path / "empty.pddl"
    empty.write_text("  \n")
    assert main(["check", str(DOM), str(empty)]) == 2
    err = capsys.readouterr().err
    assert "empty.pddl:1" in err and "empty" in err


def test_directory_instead_of_file(capsys):
    assert main(["check", str(PDDL), str(PROB)]) == 2
    assert "directory" in capsys.readouterr().err


def test_unreadable_file(tmp_path, capsys):
    f = tmp_path / "bin.pddl"
    f.write_bytes(b"(define (domain x)\n\xff\xfe)")
    assert main(["check", str(f), str(PROB)]) == 2
    err = capsys.readouterr().err
    assert "bin.pddl:2" in err and "UTF-8" in err


def test_malformed_extension_declaration(tmp_path, capsys):
    text = DOM.read_text().replace(";; hybrid: support on", ";; hybrid: support onn")
    bad = tmp_path / "ext.pddl"
    bad.write_text(text)
    assert main(["check", str(bad), str(PROB)]) == 2
    err = capsys.readouterr().err
    assert f"ext.pddl:{_line_of(text, 'support onn')}" in err and "onn" in err
