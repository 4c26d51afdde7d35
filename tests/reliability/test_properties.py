"""Property-based tests (hypothesis), each bounded (<= 40 examples, no deadline).

1. Random small STRIPS problems (text): our grounded successor function agrees
   with unified-planning's SequentialSimulator along random walks (every atom,
   the applicable set, the goal test).
2. Random scene documents: ``load_scene`` returns a Scene or raises SceneError,
   never anything else.
3. Random shape pairs and poses: the sign of our signed distance
   (hybrid.world.collision.pair_distance) agrees with fcl.collide().
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

# HYBRID_PROPERTY_SCALE=20 runs 20x the examples, randomized (a bug hunt); by default
# the examples are few and fixed, so CI is fast and deterministic
SCALE = max(1, int(os.environ.get("HYBRID_PROPERTY_SCALE", "1")))
SETTINGS = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow],
            "derandomize": SCALE == 1}

# ----------------------------------------------------------------------------- 1. STRIPS


@st.composite
def strips_problem(draw) -> tuple[str, str]:
    """A random untyped STRIPS domain (negative preconditions, equality) and problem."""
    n_obj = draw(st.integers(1, 3))
    objs = [f"o{i}" for i in range(n_obj)]
    # p0 has an argument: unified-planning only knows the type 'object' once something
    # untyped is declared (a domain of 0-ary atoms with objects is a KeyError inside its reader)
    preds = [(f"p{i}", draw(st.integers(1 if i == 0 else 0, 2)))
             for i in range(draw(st.integers(1, 3)))]

    def literal(params: list[str]) -> tuple[str, str, tuple[str, ...]] | None:
        name, ar = draw(st.sampled_from(preds))
        if ar and not params:
            return None
        args = tuple(draw(st.sampled_from(params)) for _ in range(ar))
        return name, ("(" + " ".join([name, *args]) + ")"), args

    actions = []
    for k in range(draw(st.integers(1, 3))):
        params = [f"?x{i}" for i in range(draw(st.integers(0, 2)))]
        pre, add, dele = [], [], []
        for _ in range(draw(st.integers(0, 3))):
            lit = literal(params)
            if lit:
                pre.append(lit[1] if draw(st.booleans()) else f"(not {lit[1]})")
        if len(params) == 2 and draw(st.booleans()):
            pre.append(f"(not (= {params[0]} {params[1]}))")
        for _ in range(draw(st.integers(1, 3))):
            lit = literal(params)
            if lit:
                (add if draw(st.booleans()) else dele).append(lit[1])
        # distinct literals: unified-planning 1.3's grounder crashes on a repeated static
        # precondition (ValueError in list.remove); no atom both added and deleted
        pre = list(dict.fromkeys(pre))
        add = list(dict.fromkeys(add))
        eff = add + [f"(not {d})" for d in dict.fromkeys(dele) if d not in add]
        if not eff:
            continue
        actions.append(
            f"  (:action a{k}\n    :parameters ({' '.join(params)})\n"
            f"    :precondition (and {' '.join(pre)})\n    :effect (and {' '.join(eff)}))")
    if not actions:
        actions.append("  (:action noop :parameters (?x) :precondition (and) "
                       f"\n    :effect (and (p0{' ?x' * preds[0][1]})))")
    pred_decl = " ".join("(" + " ".join([n, *[f"?v{i}" for i in range(a)]]) + ")" for n, a in preds)
    domain = (f"(define (domain rnd)\n  (:requirements :strips :negative-preconditions :equality)\n"
              f"  (:predicates {pred_decl})\n" + "\n".join(actions) + "\n)\n")
    ground = [("(" + " ".join([n, *args]) + ")") for n, a in preds
              for args in _tuples(objs, a)]
    init = [g for g in ground if draw(st.booleans())]
    goal = draw(st.lists(st.sampled_from(ground), min_size=1, max_size=2, unique=True))
    problem = (f"(define (problem rnd-p)\n  (:domain rnd)\n  (:objects {' '.join(objs)})\n"
               f"  (:init {' '.join(init)})\n  (:goal (and {' '.join(goal)}))\n)\n")
    return domain, problem


def _tuples(objs: list[str], k: int) -> list[tuple[str, ...]]:
    if k == 0:
        return [()]
    return [(o, *rest) for o in objs for rest in _tuples(objs, k - 1)]


@settings(max_examples=35 * SCALE, **SETTINGS)
@given(strips_problem(), st.integers(0, 2**31 - 1))
def test_successor_matches_up_simulator(pddl, seed):
    from unified_planning.shortcuts import FluentExp, SequentialSimulator, get_environment

    from hybrid.symbolic import load_task

    get_environment().credits_stream = None
    domain, problem = pddl
    with tempfile.TemporaryDirectory() as tmp:
        d, p = Path(tmp) / "d.pddl", Path(tmp) / "p.pddl"
        d.write_text(domain)
        p.write_text(problem)
        task = load_task(d, p)
    pr = task.up_problem
    objects = {o.name: o for o in pr.all_objects}
    fluents = {f.name: f for f in pr.fluents}
    exprs = []
    for i in range(task.num_atoms):
        name, *args = task.atom_name(i).strip("()").split()
        exprs.append(FluentExp(fluents[name], [objects[a] for a in args]))
    rng = np.random.default_rng(seed)
    with SequentialSimulator(problem=pr) as sim:
        us, s = sim.get_initial_state(), task.init
        for step in range(6):
            for i, e in enumerate(exprs):
                assert us.get_value(e).bool_constant_value() == bool((s >> i) & 1), \
                    f"step {step}: {task.atom_name(i)}\n{domain}\n{problem}"
            theirs = {f"({a.name}" + "".join(f" {q}" for q in params) + ")"
                      for a, params in sim.get_applicable_actions(us)}
            ours = task.applicable(s)
            assert {task.action_name(a) for a in ours} == theirs, f"{domain}\n{problem}"
            assert task.is_goal(s) == sim.is_goal(us)
            if not ours:
                break
            hypothesis.event(f"walk reaches step {step + 1}")
            a = ours[int(rng.integers(len(ours)))]
            name, *args = task.action_name(a).strip("()").split()
            us = sim.apply(us, pr.action(name), [objects[x] for x in args])
            s = task.successor(s, a)


# ----------------------------------------------------------------------------- 2. scenes

KEYS = ["robot", "objects", "shape", "size", "position", "yaw", "quaternion", "fixed", "color",
        "joints", "gripper", "name", "type", "parent", "axis", "limits", "home", "origin", "xyz",
        "rpy", "shapes", "side", "target", "c1", "b1"]
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.integers(-10, 10), st.sampled_from([0, -1, 1e300, -0.0, 0.02, 0.6]))
LEAVES = st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=6),
                   st.sampled_from(["box", "cylinder", "cup", "sphere", "default", "nope.yaml",
                                    "revolute", "free", "world"]))
DOCS = st.recursive(LEAVES, lambda ch: st.one_of(
    st.lists(ch, max_size=4), st.dictionaries(st.sampled_from(KEYS), ch, max_size=5)),
    max_leaves=25)


@st.composite
def scene_doc(draw):
    """A valid scene (pieces resting on the side table) with 0-2 fields replaced by
    random values; sometimes any document at all."""
    if draw(st.integers(0, 5)) == 0:
        return draw(DOCS)
    objects: dict = {"side": {"shape": "box", "size": [1.7, 2.5, 0.04],
                              "position": [-1.15, 0.0, 0.58], "fixed": True}}
    for k in range(draw(st.integers(1, 3))):
        shape = draw(st.sampled_from(["box", "cylinder", "cup"]))
        size = ([draw(st.floats(0.01, 0.3)) for _ in range(3)] if shape == "box"
                else [draw(st.floats(0.01, 0.15)), draw(st.floats(0.01, 0.3))])
        h = size[2] if shape == "box" else size[1]
        objects[f"c{k}"] = {"shape": shape, "size": size,
                            "position": [-1.6 + 0.5 * k, draw(st.floats(-1, 1)), 0.6 + h / 2],
                            "yaw": draw(st.floats(-4, 4))}
    doc: dict = {"robot": "default", "objects": objects}
    for _ in range(draw(st.integers(0, 2))):
        name = draw(st.sampled_from(sorted(objects)))
        key = draw(st.sampled_from(["shape", "size", "position", "yaw", "quaternion", "fixed",
                                    "color", "extra", "robot", "objects"]))
        value = draw(st.one_of(NUMBERS, DOCS, st.lists(NUMBERS, max_size=4)))
        if key in ("robot", "objects"):
            doc[key] = value
        else:
            objects[name][key] = value
    return doc


@settings(max_examples=40 * SCALE, **SETTINGS)
@given(scene_doc(), st.booleans())
def test_load_scene_raises_only_scene_error(doc, as_text):
    from hybrid.errors import SceneError
    from hybrid.world import Scene, load_scene

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "scene.yaml"
        text = yaml.safe_dump(doc, allow_unicode=True)
        if as_text:  # also garbage around valid YAML: a truncated document
            text = text[: max(1, len(text) * 2 // 3)]
        f.write_text(text, encoding="utf-8")
        try:
            sc = load_scene(f)
        except SceneError as exc:
            hypothesis.event("SceneError")
            assert str(exc)
            assert "scene.yaml" in str(exc)  # names the file
        else:
            hypothesis.event("loaded")
            assert isinstance(sc, Scene)
            for o in sc.objects.values():
                assert all(math.isfinite(v) and v > 0 for v in o.size)
                assert np.all(np.isfinite(o.position))


# ----------------------------------------------------------------------------- 3. distance

SHAPE = st.one_of(
    st.tuples(st.just("box"), st.tuples(*[st.floats(0.02, 0.6)] * 3)),
    st.tuples(st.just("cylinder"), st.tuples(st.floats(0.02, 0.3), st.floats(0.02, 0.6))))
POSE = st.tuples(st.tuples(*[st.floats(-0.5, 0.5)] * 3),
                 st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: sum(v * v for v in q) > 1e-2))


@settings(max_examples=50 * SCALE, **SETTINGS)
@given(SHAPE, SHAPE, POSE, POSE)
def test_signed_distance_sign_matches_fcl_collide(s1, s2, pose1, pose2):
    import fcl

    from hybrid.world.collision import fcl_geometry, pair_distance

    def obj(shape, pose):
        q = np.asarray(pose[1], float)
        q /= np.linalg.norm(q)
        return fcl.CollisionObject(fcl_geometry(*shape), fcl.Transform(q, np.asarray(pose[0], float)))

    o1, o2 = obj(s1, pose1), obj(s2, pose2)
    d, p1, p2 = pair_distance(o1, o2)
    hit = fcl.collide(o1, o2, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    assert math.isfinite(d)
    if d > 1e-6:
        assert not hit, f"distance {d} but fcl.collide says they collide"
        assert np.linalg.norm(p2 - p1) == pytest.approx(d, rel=1e-3, abs=1e-6)
    elif d < -1e-6:
        assert hit, f"penetration {-d} but fcl.collide says they are apart"
