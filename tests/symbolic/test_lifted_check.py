"""The lifted plan check (``hybrid.symbolic.lifted_check``), the validator for what
unified-planning cannot represent: derived predicates against a closure computed by
hand, verdicts against unified-planning's validator where both apply, and plans of
the shared corpus (skipped where absent)."""

from __future__ import annotations

import numpy as np
import pytest
from test_pddl_features import (
    ADL_CORPUS,
    ADL_DOMAIN,
    ADL_PROBLEM,
    DERIVED_DOMAIN,
    DERIVED_PROBLEM,
    _closure,
    _write,
    needs_adl_corpus,
)

from hybrid.search.pddl import validate_plan
from hybrid.symbolic import load_task
from hybrid.symbolic.lifted_check import _World, check_plan, parse


def test_derived_closure_by_hand(tmp_path):
    d, p = _write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM)
    w = _World(*parse(d, p)[:2])
    assert w.strata == [{"reach"}, {"isolated"}]  # isolated uses reach negatively
    nodes = list("abcde")
    rng = np.random.default_rng(1)
    for _ in range(20):
        edges = {(x, y) for x in nodes for y in nodes if rng.random() < 0.15}
        state = w.close(frozenset(("edge", x, y) for x, y in edges))
        reach = _closure(edges, nodes)
        assert {a[1:] for a in state if a[0] == "reach"} == reach
        assert {a[1] for a in state if a[0] == "isolated"} == {
            x for x in nodes if not any((y, x) in reach for y in nodes)}


def test_derived_plans_valid_and_invalid(tmp_path):
    d, p = _write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM)
    assert check_plan(d, p, ["(link c e)"]).valid  # a->b->c->e, and d reaches d
    r = check_plan(d, p, ["(link c e)", "(unlink d d)"])
    assert not r.valid and "goal" in r.reason  # d isolated now
    r = check_plan(d, p, ["(unlink a c)"])
    assert not r.valid and r.reason.startswith("step 0") and "precondition" in r.reason
    assert not check_plan(d, p, ["(link c e f)"]).valid
    assert not check_plan(d, p, ["(fly c e)"]).valid
    # the dispatch in validate_plan, through our task
    task = load_task(d, p)
    assert validate_plan(task, [task.action_index("(link c e)")]).valid
    assert not validate_plan(task, [task.action_index("(link b e)"), task.action_index("(unlink d d)")]).valid


def test_negative_cycle_is_refused(tmp_path):
    dom = DERIVED_DOMAIN.replace("(forall (?y - node) (not (reach ?y ?x)))", "(not (isolated ?x))")
    d, p = _write(tmp_path, dom, DERIVED_PROBLEM)
    with pytest.raises(ValueError, match="stratifiable"):
        check_plan(d, p, [])


def test_agrees_with_unified_planning_on_adl(tmp_path):
    """Random plans (walks, then corrupted) get the same verdict from both checkers."""
    from hybrid.search.pddl import UP_VALIDATOR, validator_name

    d, p = _write(tmp_path, ADL_DOMAIN, ADL_PROBLEM)
    task = load_task(d, p)
    assert validator_name(task) == UP_VALIDATOR
    rng = np.random.default_rng(0)
    verdicts = []
    for _ in range(12):
        s, plan = task.init, []
        for _ in range(int(rng.integers(1, 6))):
            app = task.applicable(s)
            a = int(app[int(rng.integers(len(app)))])
            plan.append(a)
            s = task.successor(s, a)
        if rng.random() < 0.5:  # an action out of place
            plan[int(rng.integers(len(plan)))] = int(rng.integers(task.num_actions))
        up = validate_plan(task, plan).valid
        ours = check_plan(d, p, [task.action_name(a) for a in plan]).valid
        assert ours == up, [task.action_name(a) for a in plan]
        verdicts.append(up)
    assert any(verdicts) and not all(verdicts)  # both kinds were checked


@needs_adl_corpus
def test_corpus_derived_plan():
    from hybrid.lgp import SymbolicBackend
    from hybrid.search.best_first import BestFirst
    from hybrid.search.core import Limits, SearchProblem

    base = ADL_CORPUS / "philosophers-derived"
    d, p = base / "domain.pddl", base / "instance-1.pddl"
    task = load_task(d, p)
    res = BestFirst().search(SearchProblem(task, SymbolicBackend(task), Limits(time_limit=30)))
    assert res.found
    names = [task.action_name(a) for a in res.best_skeleton]
    ok = check_plan(d, p, names)
    assert ok.valid and ok.cost == len(names)
    assert not check_plan(d, p, names[1:]).valid
    assert not check_plan(d, p, names[:-1]).valid


def test_hybrid_validate_uses_the_lifted_check_for_derived(tmp_path, capsys):
    """unified-planning reads the domain with its :derived sections cut out, so its
    verdict on such a plan means nothing: ``hybrid validate`` must not ask it."""
    import json

    from hybrid.cli import main

    d, p = _write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM)
    out = tmp_path / "r.json"
    assert main(["plan", str(d), str(p), "--json", str(out), "--quiet"]) == 0
    assert main(["validate", str(d), str(p), str(out)]) == 0
    doc = json.loads(out.read_text())
    doc["plan"] = doc["plan"] + ["(unlink d d)"]  # d becomes isolated: goal broken
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["validate", str(d), str(p), str(bad)]) == 1
    assert "lifted plan check rejects" in capsys.readouterr().out
