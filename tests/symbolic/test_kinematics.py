"""The movable/support extension: declarations, errors, and kinematic structures of states."""

from __future__ import annotations

import pytest
from symbolic_corpus import CORPUS, PDDL, needs_corpus

from hybrid.errors import PDDLError
from hybrid.symbolic import load_task

TOWER = (PDDL / "tower" / "domain.pddl", PDDL / "tower" / "tower-3.pddl")
BLOCKS = (PDDL / "blocksworld" / "domain.pddl", PDDL / "blocksworld" / "blocks-3.pddl")
CUP = (PDDL / "cup" / "domain.pddl", PDDL / "cup" / "cup-6.pddl")


def test_extension_parsed():
    task = load_task(*TOWER)
    ext = task.extension
    assert (ext.support, ext.grasp, ext.movable, ext.fixed_types) == (
        ("on",), ("holding",), ("movable",), ("table",))


def test_tower_board_on_two_posts():
    task = load_task(*TOWER)
    s = task.state_from_atoms(["(on c1 target)", "(on c2 target)", "(on b1 c1)", "(on b1 c2)",
                               "(movable c1)", "(movable c2)", "(movable b1)", "(handempty)"])
    ks = task.kinematics(s)
    assert dict(ks.supports) == {"c1": ("target",), "c2": ("target",), "b1": ("c1", "c2")}
    assert ks.held is None
    assert ks.movable == {"c1", "c2", "b1"}
    assert ks.fixed == {"side", "target"}
    assert ks.depth["b1"] == 3 and ks.depth["target"] == 1
    assert ks.above("target") == ("b1", "c1", "c2")
    assert ks.children["c1"] == ("b1",)


def test_tower_held_piece_has_no_support():
    task = load_task(*TOWER)
    s = task.state_from_atoms(["(on c1 side)", "(on b1 side)", "(holding c2)"])
    ks = task.kinematics(s)
    assert ks.held == "c2"
    assert "c2" not in ks.supports
    assert dict(ks.supports) == {"c1": ("side",), "b1": ("side",)}
    assert ks.movable == frozenset()


def test_tower_structure_follows_actions():
    task = load_task(*TOWER)
    s = task.init
    for name in ["(pick c1 side)", "(place-post-on-table c1 target)", "(pick c2 side)",
                 "(place-post-on-table c2 target)", "(pick b1 side)",
                 "(place-board-on-two-posts b1 c1 c2)"]:
        a = task.action_index(name)
        assert a in task.applicable(s), name
        s = task.successor(s, a)
    ks = task.kinematics(s)
    assert ks.supports["b1"] == ("c1", "c2")
    assert ks.movable == {"c1", "c2", "b1"}
    assert task.applicable(s) == []  # every piece manipulated once: nothing left to do
    assert task.is_goal(s)


def test_blocksworld_stack():
    task = load_task(*BLOCKS)
    s = task.state_from_atoms(["(on b1 table)", "(on b2 b1)", "(on b3 b2)", "(clear b3)",
                               "(handempty)", "(movable b2)", "(movable b3)"])
    ks = task.kinematics(s)
    assert dict(ks.supports) == {"b1": ("table",), "b2": ("b1",), "b3": ("b2",)}
    assert ks.above("b1") == ("b2", "b3")
    assert ks.order == ("table", "b1", "b2", "b3")
    assert ks.movable == {"b2", "b3"} and ks.fixed == {"table"} and ks.held is None


def test_blocksworld_initial_and_holding():
    task = load_task(*BLOCKS)
    ks = task.kinematics(task.init)
    assert dict(ks.supports) == {"b1": ("table",), "b2": ("table",), "b3": ("b1",)}
    s = task.successor(task.init, task.action_index("(unstack b3 b1)"))
    ks = task.kinematics(s)
    assert ks.held == "b3" and "b3" not in ks.supports
    s = task.successor(s, task.action_index("(stack b3 b2)"))
    ks = task.kinematics(s)
    assert ks.supports["b3"] == ("b2",) and ks.movable == {"b3"} and ks.held is None
    assert ks.key() != task.kinematics(task.init).key()


def test_cup_on_block():
    task = load_task(*CUP)
    s = task.init
    for name in ["(pick k1 table)", "(place-post-on-table k1 table)", "(pick cup table)",
                 "(place-cup-on-block cup k1)"]:
        s = task.successor(s, task.action_index(name))
    ks = task.kinematics(s)
    assert ks.supports["cup"] == ("k1",) and ks.depth["cup"] == 3
    # nothing can be put on the cup
    assert not any("cup" in task.action_name(a).split()[2:] for a in range(task.num_actions)
                   if task.action_name(a).startswith("(place"))


@needs_corpus
def test_classical_domain_has_empty_kinematics():
    d = CORPUS / "classical-domains" / "blocks"
    task = load_task(d / "domain.pddl", d / "probBLOCKS-4-0.pddl")
    assert not task.extension.declared
    ks = task.kinematics(task.init)
    assert dict(ks.supports) == {} and ks.held is None and not ks.movable and not ks.fixed


@pytest.mark.parametrize("decl,words", [
    (";; hybrid: support onn\n", ["onn", "no predicate"]),
    (";; hybrid: support holding\n", ["holding", "2"]),
    (";; hybrid: grasp handempty\n", ["grasp", "handempty", "1 or 2"]),
    (";; hybrid: movable clear2\n", ["clear2"]),
    (";; hybrid: fixed tabel\n", ["tabel", "type"]),
    (";; hybrid: suport on\n", ["suport", "role"]),
    (";; hybrid: support\n", ["exactly one"]),
    (";; hybrid: support on clear\n", ["exactly one"]),
])
def test_malformed_declaration(tmp_path, decl, words):
    dom = (PDDL / "blocksworld" / "domain.pddl").read_text()
    lines = dom.splitlines(keepends=True)
    bad = "".join(lines[:2]) + decl + "".join(lines[2:])  # the declaration is on line 3
    d = tmp_path / "bad-domain.pddl"
    d.write_text(bad)
    with pytest.raises(PDDLError) as ei:
        load_task(d, BLOCKS[1])
    err = ei.value
    assert err.file is not None and str(err.file).endswith("bad-domain.pddl")
    assert err.line == 3
    for w in words:
        assert w in err.message, (w, err.message)


def test_grasp_may_be_binary(tmp_path):
    dom = (PDDL / "blocksworld" / "domain.pddl").read_text()
    text = dom.replace(";; hybrid: grasp holding", ";; hybrid: grasp in-hand").replace(
        "(movable ?x - block))", "(movable ?x - block)\n    (in-hand ?x - block ?g - surface))")
    d = tmp_path / "d.pddl"
    d.write_text(text)
    task = load_task(d, BLOCKS[1])
    assert task.extension.grasp == ("in-hand",)
    assert task.kinematics(task.init).held is None


def _ks(supports, held=None):
    from hybrid.symbolic.kinematics import KinematicStructure

    names = set(supports) | {y for ys in supports.values() for y in ys} | ({held} if held else set())
    return KinematicStructure(supports={k: tuple(sorted(v)) for k, v in supports.items()}, held=held,
                              movable=frozenset(n for n in names if n != "table"),
                              fixed=frozenset({"table"}), objects=tuple(sorted(names)))


# posts p*, boards A* (one size) and a board B of another size
_CLS = {**{f"p{i}": "post" for i in range(1, 7)}, "A1": "boardA", "A2": "boardA", "B": "boardB"}


def test_shape_key_equates_relabellings_of_identical_objects():
    one = _ks({"p1": ["table"], "p2": ["table"], "A1": ["p1", "p2"], "p3": ["A1"], "B": ["p3"]})
    swap = _ks({"p2": ["table"], "p3": ["table"], "A2": ["p2", "p3"], "p1": ["A2"], "B": ["p1"]})
    assert one.key() != swap.key()
    assert one.shape_key(_CLS) == swap.shape_key(_CLS)
    # the same relabelling with a board of the other size on top is another geometry
    other = _ks({"p1": ["table"], "p2": ["table"], "B": ["p1", "p2"], "p3": ["B"], "A1": ["p3"]})
    assert one.shape_key(_CLS) != other.shape_key(_CLS)
    # without classes every object is only itself
    assert one.shape_key({}) != swap.shape_key({})
    # the held object counts by its class
    assert (_ks({"p1": ["table"]}, held="p2").shape_key(_CLS)
            == _ks({"p2": ["table"]}, held="p1").shape_key(_CLS)
            != _ks({"p1": ["table"]}, held="A1").shape_key(_CLS))


def test_shape_key_tells_apart_structures_with_the_same_paths_from_the_table():
    # two boards with one post each, or one board with both posts: every object has the
    # same chain of classes down to the table, so only the trees above tell them apart
    a = _ks({"A1": ["table"], "A2": ["table"], "p1": ["A1"], "p2": ["A2"]})
    b = _ks({"A1": ["table"], "A2": ["table"], "p1": ["A1"], "p2": ["A1"]})
    assert a.shape_key(_CLS) != b.shape_key(_CLS)
    # a board on two posts against two boards sharing a post
    c = _ks({"p1": ["table"], "p2": ["table"], "p3": ["table"], "A1": ["p1", "p2"], "A2": ["p2", "p3"]})
    d = _ks({"p1": ["table"], "p2": ["table"], "p3": ["table"], "A1": ["p1", "p2"], "A2": ["p1", "p2"]})
    assert c.shape_key(_CLS) != d.shape_key(_CLS)
