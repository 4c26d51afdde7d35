"""PDDL beyond typed STRIPS: action costs in both IPC forms, lenient inputs, the join
order, ADL (against unified-planning's simulator) and derived predicates (against a
hand-computed closure)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from symbolic_corpus import REPO
from test_grounding import COST_DOMAIN, COST_PROBLEM

from hybrid.errors import PDDLError
from hybrid.symbolic import load_task

ADL_CORPUS = (REPO / ".." / "shared" / "corpus" / "pddl-adl").resolve()
needs_adl_corpus = pytest.mark.skipif(not ADL_CORPUS.is_dir(),
                                      reason="../shared/corpus/pddl-adl absent")


def _write(tmp_path: Path, domain: str, problem: str) -> tuple[Path, Path]:
    d, p = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    d.write_text(domain)
    p.write_text(problem)
    return d, p


# ---------------------------------------------------------------- action costs
IPC_COST_PROBLEM = COST_PROBLEM.replace("(:init (at x)", "(:init (= (total-cost) 0) (at x)")


@pytest.mark.parametrize("problem", [COST_PROBLEM, IPC_COST_PROBLEM], ids=["increase", "metric"])
def test_action_costs_both_ipc_forms(tmp_path, problem):
    task = load_task(*_write(tmp_path, COST_DOMAIN, problem))
    if "(= (total-cost) 0)" in problem:
        # unified-planning moved the costs into the metric and dropped the increase effects
        kinds = [type(m).__name__ for m in task.up_problem.quality_metrics]
        assert kinds == ["MinimizeActionCosts"]
        assert not any(e.is_increase() for a in task.up_problem.actions for e in a.effects)
    assert task.grounding.has_costs
    assert task.action_cost(task.action_index("(drive x y)")) == 3.0
    assert task.action_cost(task.action_index("(drive x z)")) == 10.0
    assert task.action_cost(task.action_index("(wait y)")) == 2.0
    assert task.action_cost(task.action_index("(look z)")) == 0.0


def test_unit_metric_costs_are_ones(tmp_path):
    dom = COST_DOMAIN.replace("(increase (total-cost) (len ?a ?b))", "(increase (total-cost) 1)") \
        .replace("(increase (total-cost) 2)", "(increase (total-cost) 1)") \
        .replace(":effect (visited ?a))", ":effect (and (visited ?a) (increase (total-cost) 1)))")
    task = load_task(*_write(tmp_path, dom, IPC_COST_PROBLEM))
    assert task.grounding.has_costs and np.all(task.grounding.cost == 1.0)


def test_increase_of_another_fluent_is_not_a_cost(tmp_path):
    dom = COST_DOMAIN.replace("(total-cost) - number", "(total-cost) (load) - number") \
        .replace("(increase (total-cost) 2)", "(increase (load) 2)")
    with pytest.raises(PDDLError) as ei:
        load_task(*_write(tmp_path, dom, IPC_COST_PROBLEM))
    assert "'load'" in ei.value.message and ei.value.line is not None


def test_maximize_total_cost_is_refused(tmp_path):
    prob = IPC_COST_PROBLEM.replace("minimize", "maximize")
    with pytest.raises(PDDLError) as ei:
        load_task(*_write(tmp_path, COST_DOMAIN, prob))
    assert "maximize" in ei.value.message and ei.value.line is not None


@needs_adl_corpus
def test_pegsol_costs_from_the_metric():
    d = ADL_CORPUS / "pegsol-costs"
    task = load_task(d / "domain.pddl", d / "instance-1.pddl")
    costs = task.schema_counts()
    assert task.grounding.has_costs
    # jump-new-move costs 1, jump-continue-move and end-move 0 (the domain's increases)
    for a in range(task.num_actions):
        name = task.action_name(a)
        want = 1.0 if name.startswith("(jump-new-move") else 0.0
        assert task.action_cost(a) == want, name
    assert costs


# ---------------------------------------------------------------- lenient inputs
ROBOT_DOMAIN = """(define (domain robots)
  (:requirements :strips {typing})
  (:types robot room)
  (:predicates (at ?r - robot ?x - room) (door ?x ?y - room))
  (:action go :parameters (?r - robot ?x ?y - room)
    :precondition (and (at ?r ?x) (door ?x ?y))
    :effect (and (at ?r ?y) (not (at ?r ?x)))))"""
ROBOT_PROBLEM = """(define (problem r) (:domain robots)
  (:objects {robot} - robot a b - room)
  (:init (at {robot} a) (door a b)) (:goal (at {robot} b)))"""


def test_types_without_typing_one_warning(tmp_path):
    task = load_task(*_write(tmp_path, ROBOT_DOMAIN.format(typing=""),
                             ROBOT_PROBLEM.format(robot="r1")), warn=False)
    assert len(task.warnings) == 1 and ":typing" in task.warnings[0]
    assert "domain.pddl:3" in task.warnings[0]
    assert task.num_actions == 1


def test_object_named_like_its_type(tmp_path, caplog):
    task = load_task(*_write(tmp_path, ROBOT_DOMAIN.format(typing=":typing"),
                             ROBOT_PROBLEM.format(robot="robot")))
    assert len(task.warnings) == 1 and "'robot'" in task.warnings[0]
    assert [r.getMessage() for r in caplog.records] == task.warnings  # logged once
    s = task.successor(task.init, task.action_index("(go robot a b)"))
    assert task.is_goal(s)


def test_case_differences_one_warning(tmp_path):
    prob = ROBOT_PROBLEM.format(robot="R1").replace("(door a b)", "(DOOR A B)") \
        .replace("(:objects R1 - robot a b", "(:objects R1 - ROBOT a b")
    task = load_task(*_write(tmp_path, ROBOT_DOMAIN.format(typing=":typing"), prob), warn=False)
    assert len(task.warnings) == 1 and "differ only in case" in task.warnings[0]
    assert task.is_goal(task.successor(task.init, task.action_index("(go r1 a b)")))


def test_clean_input_no_warning(tmp_path):
    task = load_task(*_write(tmp_path, ROBOT_DOMAIN.format(typing=":typing"),
                             ROBOT_PROBLEM.format(robot="r1")), warn=False)
    assert task.warnings == []


# ---------------------------------------------------------------- join order
SOKO_DOMAIN = """(define (domain soko)
  (:requirements :typing)
  (:types thing location direction - object player stone - thing)
  (:predicates (clear ?l - location) (at ?t - thing ?l - location)
               (move-dir ?from ?to - location ?dir - direction) (is-goal ?l - location))
  (:action push :parameters (?p - player ?s - stone ?ppos ?from ?to - location ?dir - direction)
    :precondition (and (at ?p ?ppos) (at ?s ?from) (clear ?to) (move-dir ?ppos ?from ?dir)
                       (move-dir ?from ?to ?dir) (not (is-goal ?to)))
    :effect (and (not (at ?p ?ppos)) (not (at ?s ?from)) (not (clear ?to)) (at ?p ?from)
                 (at ?s ?to) (clear ?ppos))))"""


def _soko_problem(n: int, stones: int) -> str:
    cells = [f"c{i}-{j}" for i in range(n) for j in range(n)]
    facts = []
    for i in range(n):
        for j in range(n):
            if j + 1 < n:
                facts += [f"(move-dir c{i}-{j} c{i}-{j + 1} right)", f"(move-dir c{i}-{j + 1} c{i}-{j} left)"]
            if i + 1 < n:
                facts += [f"(move-dir c{i}-{j} c{i + 1}-{j} down)", f"(move-dir c{i + 1}-{j} c{i}-{j} up)"]
    stone_names = [f"s{k}" for k in range(stones)]
    facts += ["(at p c0-0)"] + [f"(at s{k} c1-{k + 1})" for k in range(stones)]
    facts += [f"(clear {c})" for c in cells[1:] if not c.startswith("c1-")]
    facts += [f"(is-goal c{n - 1}-{n - 1})"]
    return (f"(define (problem soko{n}) (:domain soko) (:objects p - player "
            f"{' '.join(stone_names)} - stone {' '.join(cells)} - location "
            f"up down left right - direction) (:init {' '.join(facts)}) "
            f"(:goal (at s0 c{n - 1}-{n - 2})))")


def test_join_order_grounds_what_declaration_order_cannot(tmp_path):
    from hybrid.symbolic import grounding

    n, stones = 20, 4
    L = n * n
    # declaration order: player x stones x L^3 rows before ?dir prunes (the old refusal)
    assert stones * L**3 > grounding.MAX_JOIN_ROWS
    task = load_task(*_write(tmp_path, SOKO_DOMAIN, _soko_problem(n, stones)))
    # (ppos, from, to) in a straight line: 2 * n * (n - 2) per axis and sense, times the
    # stones, less the 2 lines that end on the goal cell (not (is-goal ?to))
    want = stones * (2 * 2 * n * (n - 2) - 2)
    assert task.schema_counts()["push"] == want
    assert "(push p s0 c0-1 c1-1 c2-1 down)" in {task.action_name(a) for a in range(task.num_actions)}
    with pytest.raises(KeyError):
        task.action_index("(push p s0 c0-1 c1-1 c2-2 down)")
    # a guard against falling back to the L^3 join (minutes), loose enough for a loaded
    # machine (1.7 s seen with four sessions beside it; about 0.3 s when quiet)
    assert task.ground_time_s < 10.0, task.ground_time_s


# ---------------------------------------------------------------- ADL, by hand
ADL_DOMAIN = """(define (domain lights)
  (:requirements :adl)
  (:types room lamp)
  (:predicates (on ?l - lamp) (in ?l - lamp ?r - room) (here ?r - room) (dark ?r - room)
               (visited ?r - room) (broken ?l - lamp))
  (:action switch-all :parameters (?r - room)
    :precondition (and (here ?r) (exists (?l - lamp) (and (in ?l ?r) (not (broken ?l)))))
    :effect (and (forall (?l - lamp) (when (and (in ?l ?r) (not (broken ?l))) (on ?l)))
                 (not (dark ?r))))
  (:action go :parameters (?a ?b - room)
    :precondition (and (here ?a) (not (= ?a ?b)) (or (not (dark ?a)) (visited ?b)))
    :effect (and (here ?b) (not (here ?a)) (visited ?b)))
  (:action break :parameters (?l - lamp)
    :precondition (imply (on ?l) (forall (?r - room) (not (here ?r))))
    :effect (broken ?l)))"""
ADL_PROBLEM = """(define (problem p) (:domain lights)
  (:objects r1 r2 - room l1 l2 l3 - lamp)
  (:init (here r1) (dark r1) (dark r2) (in l1 r1) (in l2 r1) (in l3 r2) (broken l2))
  (:goal (forall (?l - lamp) (or (on ?l) (broken ?l)))))"""


def test_adl_by_hand(tmp_path):
    task = load_task(*_write(tmp_path, ADL_DOMAIN, ADL_PROBLEM))
    assert {"ADL preconditions", "conditional effects"} <= set(task.features)
    s = task.init
    names = {task.action_name(a) for a in task.applicable(s)}
    # dark r1 and r2 not visited: no go; switch-all r1 (l1 works); break: none is on
    assert names == {"(switch-all r1)", "(break l1)", "(break l2)", "(break l3)"}
    s = task.successor(s, task.action_index("(switch-all r1)"))
    assert task.holds(s, "(on l1)") and not task.holds(s, "(on l2)")  # l2 is broken
    assert not task.holds(s, "(on l3)") and not task.holds(s, "(dark r1)")
    assert "(break l1)" not in {task.action_name(a) for a in task.applicable(s)}  # on, r1 here
    assert not task.is_goal(s)
    s = task.successor(s, task.action_index("(go r1 r2)"))
    assert task.is_applicable(s, task.action_index("(switch-all r2)"))
    s = task.successor(s, task.action_index("(switch-all r2)"))
    assert task.is_goal(s)
    # the heuristic sees the conditional effects (without them the goal is unreachable)
    from hybrid.symbolic.heuristics import h_ff

    assert 0 < h_ff(task, task.init) < float("inf")


def _random_walks(task, steps: int, seeds: int) -> int:
    """Our applicability, successors and goal test against unified-planning's simulator;
    returns the number of steps compared."""
    from unified_planning.engines.sequential_simulator import UPSequentialSimulator

    pr = task.up_problem
    sim = UPSequentialSimulator(pr)
    acts = {a.name.lower(): a for a in pr.actions}
    objs = {o.name.lower(): o for o in pr.all_objects}

    def up_args(a):
        head, *args = task.action_name(a).strip("()").split()
        return acts[head], [objs[x] for x in args]

    compared = 0
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        s, us = task.init, sim.get_initial_state()
        for _ in range(steps):
            app = task.applicable(s)
            appset = set(app)
            for a in list(app) + rng.integers(0, task.num_actions, 20).tolist():
                assert sim.is_applicable(us, *up_args(int(a))) == (int(a) in appset), \
                    task.action_name(int(a))
            if not app:
                break
            a = app[int(rng.integers(len(app)))]
            us = sim.apply(us, *up_args(a))
            s = task.successor(s, a)
            assert task.is_goal(s) == sim.is_goal(us)
            compared += 1
    return compared


def test_adl_by_hand_against_simulator(tmp_path):
    task = load_task(*_write(tmp_path, ADL_DOMAIN, ADL_PROBLEM))
    assert _random_walks(task, 12, 4) > 0


UP_READS = ["airport-adl", "openstacks-adl", "pegsol-costs", "schedule-adl", "freecell"]


@needs_adl_corpus
@pytest.mark.parametrize("name", UP_READS)
def test_adl_corpus_random_walks_against_simulator(name):
    d = ADL_CORPUS / name
    if not (d / "domain.pddl").is_file():
        pytest.skip(f"{d} absent")
    task = load_task(d / "domain.pddl", d / "instance-1.pddl", warn=False)
    assert _random_walks(task, 15, 3) >= 3  # airport: planes take off, walks end early


# ---------------------------------------------------------------- derived predicates
DERIVED_DOMAIN = """(define (domain graph)
  (:requirements :typing :derived-predicates :negative-preconditions)
  (:types node)
  (:predicates (edge ?x ?y - node) (reach ?x ?y - node) (cut ?x - node) (isolated ?x - node))
  (:derived (reach ?x ?y - node)
     (or (edge ?x ?y) (exists (?z - node) (and (reach ?x ?z) (edge ?z ?y)))))
  (:derived (isolated ?x - node) (forall (?y - node) (not (reach ?y ?x))))
  (:action link :parameters (?x ?y - node) :precondition (not (edge ?x ?y))
     :effect (edge ?x ?y))
  (:action unlink :parameters (?x ?y - node) :precondition (edge ?x ?y)
     :effect (not (edge ?x ?y))))"""
DERIVED_PROBLEM = """(define (problem g) (:domain graph) (:objects a b c d e - node)
  (:init (edge a b) (edge b c) (edge d d))
  (:goal (and (reach a e) (not (isolated d)))))"""


def _closure(edges: set[tuple[str, str]], nodes: list[str]) -> set[tuple[str, str]]:
    reach = set(edges)
    while True:
        new = {(x, w) for x, y in reach for z, w in edges if y == z} - reach
        if not new:
            return reach
        reach |= new


def test_derived_against_hand_computed_closure(tmp_path):
    task = load_task(*_write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM))
    assert "derived predicates" in task.features
    nodes = list("abcde")
    edges = {("a", "b"), ("b", "c"), ("d", "d")}
    rng = np.random.default_rng(0)
    s = task.init
    for step in range(40):
        reach = _closure(edges, nodes)
        got = {tuple(a.strip("()").split()[1:]) for a in task.atoms(s) if a.startswith("(reach")}
        assert got == reach, step
        iso = {x for x in nodes if not any((y, x) in reach for y in nodes)}
        got_iso = {a.strip("()").split()[1] for a in task.atoms(s) if a.startswith("(isolated")}
        assert got_iso == iso, step
        assert task.is_goal(s) == (("a", "e") in reach and "d" not in iso)
        app = task.applicable(s)
        a = app[int(rng.integers(len(app)))]
        head, x, y = task.action_name(a).strip("()").split()
        edges = edges | {(x, y)} if head == "link" else edges - {(x, y)}
        s = task.successor(s, a)
    # the init closure by hand: a->b->c, d->d
    assert task.holds(task.init, "(reach a c)") and not task.holds(task.init, "(reach c a)")
    assert task.holds(task.init, "(isolated a)") and not task.holds(task.init, "(isolated d)")


def test_derived_rollout_matches_successor(tmp_path):
    task = load_task(*_write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM))
    r = task.rollout(np.random.default_rng(3), 25)
    s = task.init
    for a in r.actions:
        s = task.successor(s, a)
    assert s == r.state and len(r.actions) == 25


def test_derived_heuristic_reaches_goal(tmp_path):
    from hybrid.symbolic.heuristics import h_add, h_ff

    task = load_task(*_write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM))
    # (reach a e) needs one link (c e) or similar: derived rules cost nothing
    assert h_ff(task, task.init) == 1.0 and h_add(task, task.init) >= 1.0


def test_unstratifiable_derived_is_refused(tmp_path):
    dom = DERIVED_DOMAIN.replace("(forall (?y - node) (not (reach ?y ?x)))",
                                 "(not (isolated ?x))")
    with pytest.raises(PDDLError) as ei:
        load_task(*_write(tmp_path, dom, DERIVED_PROBLEM))
    assert "stratif" in ei.value.message and ei.value.line is not None


def test_derived_undeclared_predicate_is_located(tmp_path):
    dom = DERIVED_DOMAIN.replace("(and (reach ?x ?z) (edge ?z ?y))", "(and (reach ?x ?z) (egde ?z ?y))")
    with pytest.raises(PDDLError) as ei:
        load_task(*_write(tmp_path, dom, DERIVED_PROBLEM))
    assert "egde" in ei.value.message and ei.value.line == 5


@needs_adl_corpus
@pytest.mark.parametrize("name", ["psr-middle-derived", "philosophers-derived"])
def test_derived_corpus_loads_and_walks(name):
    d = ADL_CORPUS / name
    task = load_task(d / "domain.pddl", d / "instance-1.pddl", warn=False)
    assert task.num_actions > 0 and "derived predicates" in task.features
    r = task.rollout(np.random.default_rng(0), 20)
    s = task.init
    for a in r.actions:
        assert task.is_applicable(s, a)
        s = task.successor(s, a)
    assert s == r.state


# ---------------------------------------------------------------- the command line
def test_check_reports_costs_features_and_warnings(tmp_path, capsys):
    from hybrid.cli import main

    d, p = _write(tmp_path, COST_DOMAIN, IPC_COST_PROBLEM)
    assert main(["check", str(d), str(p)]) == 0
    out = capsys.readouterr().out
    assert "action costs: from :action-costs (total-cost): min 0, max 10" in out
    assert "features: action costs, negative preconditions" in out
    d, p = _write(tmp_path, ROBOT_DOMAIN.format(typing=""), ROBOT_PROBLEM.format(robot="robot"))
    assert main(["check", str(d), str(p)]) == 0
    cap = capsys.readouterr()
    assert "warnings: 2 (printed above)" in cap.out


def test_plan_plain_pddl_is_validated(tmp_path, capsys):
    import json

    from hybrid.cli import main

    d, p = _write(tmp_path, ADL_DOMAIN, ADL_PROBLEM)
    out = tmp_path / "r.json"
    assert main(["plan", str(d), str(p), "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["validation"] == {"validator": "unified-planning sequential_plan_validator",
                                 "valid": True, "reason": ""}
    assert "validation: VALID (unified-planning sequential_plan_validator)" in capsys.readouterr().out


def test_validation_catches_a_wrong_plan(tmp_path):
    from hybrid.cli.plan import _validate_plain

    task = load_task(*_write(tmp_path, ADL_DOMAIN, ADL_PROBLEM))
    ok = [task.action_index(a) for a in ("(switch-all r1)", "(go r1 r2)", "(switch-all r2)")]
    assert _validate_plain(task, ok)["valid"] is True
    assert _validate_plain(task, ok[:2])["valid"] is False  # goal not reached
    assert _validate_plain(task, [task.action_index("(go r1 r2)")])["valid"] is False  # dark r1


def test_plan_with_derived_predicates_is_validated_by_the_lifted_check(tmp_path, capsys):
    import json

    from hybrid.cli import main

    d, p = _write(tmp_path, DERIVED_DOMAIN, DERIVED_PROBLEM)
    out = tmp_path / "r.json"
    assert main(["plan", str(d), str(p), "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["validation"] == {"validator": "hybrid lifted check on the pddl package's parse",
                                 "valid": True, "reason": ""}
    assert len(doc["plan"]) == 1 and doc["plan"][0].startswith("(link")


def test_check_start_up_is_light():
    """``hybrid check`` imports neither scipy (unified-planning's engines pull it in
    through ConfigSpace) nor the geometry stack, and stays near 1 s of CPU; the
    engines still get the real ConfigSpace when they ask for it."""
    import subprocess
    import sys

    code = ("import resource, sys\nfrom hybrid.cli import main\n"
            "rc = main(['check', 'pddl/blocksworld/domain.pddl', 'pddl/blocksworld/blocks-4.pddl'])\n"
            "u = resource.getrusage(resource.RUSAGE_SELF)\n"
            "heavy = [m for m in ('scipy', 'ConfigSpace', 'cvxpy', 'rerun', 'fcl', 'trimesh',"
            " 'matplotlib') if m in sys.modules]\n"
            "print('HEAVY', heavy, rc)\n"
            "print('CPU', u.ru_utime + u.ru_stime)\n"
            "from unified_planning.engines.engine import Engine\n"
            "print(type(Engine.get_configuration_space()).__module__)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       timeout=120, check=False)
    assert "HEAVY [] 0" in r.stdout, r.stdout + r.stderr
    assert "ConfigSpace.configuration_space" in r.stdout, r.stdout + r.stderr
    cpu = float(r.stdout.split("CPU ")[1].split()[0])
    assert cpu < 2.0, cpu  # measured 0.8-0.9 s; the bound leaves room for a loaded machine


def test_timed_initial_literal_is_refused_with_its_place(tmp_path):
    prob = ROBOT_PROBLEM.format(robot="r1").replace("(door a b))", "(door a b) (at 10 (door b a)))")
    with pytest.raises(PDDLError) as ei:
        load_task(*_write(tmp_path, ROBOT_DOMAIN.format(typing=":typing"), prob))
    assert "timed initial literals" in ei.value.message
    line = prob.splitlines()[2]
    assert (ei.value.line, ei.value.column) == (3, line.index("(at 10") + 1)


def test_time_limit_counts_from_the_command_start(tmp_path):
    import json

    from hybrid.cli import main

    d, p = _write(tmp_path, ADL_DOMAIN, ADL_PROBLEM)
    out = tmp_path / "r.json"
    assert main(["plan", str(d), str(p), "--time-limit", "100", "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["inputs"]["time_limit"] == 100.0
    assert 0 < doc["search"]["plan_time_limit"] < 100.0  # loading came out of it
