"""Build order: the same end state with its placements bottom-up."""

from __future__ import annotations

from hybrid.lgp import DefaultBackend
from hybrid.lgp.default import rollout_state
from hybrid.lgp.order import bottom_up
from hybrid.objectives import get_objective
from tests.lgp.test_backend import ROOT, _act, _tower


def _heights_of_placements(task, skel, poses):
    out, s = [], task.init
    for a in skel:
        before = task.kinematics(s).held
        s = task.successor(s, a)
        if before is not None and task.kinematics(s).held is None:
            out.append(float(poses[before][2]))
    return out


def test_bottom_up_places_the_low_post_before_the_board_above_it():
    task, scene = _tower("tower-3")
    be = DefaultBackend(task, scene, get_objective("tower"))
    skel = _act(task, "(pick c1 side)", "(place-post-on-table c1 target)",
                "(pick b1 side)", "(place-board-on-post b1 c1)",
                "(pick c2 side)", "(place-post-on-table c2 target)")
    end = be.end_state(skel)
    assert end.feasible
    out = bottom_up(task, skel, end.poses)
    assert out == tuple(skel[:2] + skel[4:] + skel[2:4])  # c2 (on the table) before b1 (on c1)
    assert rollout_state(task, out) == rollout_state(task, skel)
    h = _heights_of_placements(task, out, end.poses)
    assert h == sorted(h) and h != _heights_of_placements(task, skel, end.poses)
    assert be.build_order(skel, end) == out
    # already bottom-up: the same skeleton
    assert bottom_up(task, out, end.poses) == out


class _Hand:
    """A fake task: actions ('pick', x) and ('place', x); a state is (held, placed)."""

    init = (None, ())

    def __init__(self, acts):
        self.acts = acts

    def kinematics(self, s):
        return type("KS", (), {"held": s[0]})()

    def is_applicable(self, s, a):
        kind, x = self.acts[a]
        return (s[0] is None) if kind == "pick" else (s[0] == x)

    def successor(self, s, a):
        kind, x = self.acts[a]
        return (x, s[1]) if kind == "pick" else (None, s[1] + (x,))


def test_bottom_up_leaves_plans_it_cannot_reorder():
    acts = [("pick", "a"), ("place", "a"), ("pick", "b"), ("place", "b")]
    poses = {"a": (0, 0, 2.0), "b": (0, 0, 1.0)}  # b ends lower: b's run should go first
    free = _Hand(acts)  # the end state is the set of placed objects
    free.successor = lambda s, a: ((acts[a][1], s[1]) if acts[a][0] == "pick"
                                   else (None, tuple(sorted(s[1] + (acts[a][1],)))))
    assert bottom_up(free, (0, 1, 2, 3), poses) == (2, 3, 0, 1)
    # where the order itself is part of the end state, reordering would change it: unchanged
    assert bottom_up(_Hand(acts), (0, 1, 2, 3), poses) == (0, 1, 2, 3)
    # an object moved twice, a plan that ends holding, an object without a pose: unchanged
    assert bottom_up(free, (0, 1, 2, 3, 0, 1), poses) == (0, 1, 2, 3, 0, 1)
    assert bottom_up(free, (0, 1, 2, 3, 0), poses) == (0, 1, 2, 3, 0)
    assert bottom_up(free, (0, 1, 2, 3), {"a": (0, 0, 2.0)}) == (0, 1, 2, 3)


def test_plan_reports_the_reordered_skeleton_that_levels_2_3_ran():
    import hybrid

    pr = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-3.pddl",
                     scene=ROOT / "geometry/tower-3.yaml")
    sol = hybrid.plan(pr, search="best-first", seed=0, levels="keyframes")
    assert sol.feasible
    h = _heights_of_placements(pr.task, sol.skeleton, sol.end.poses)
    assert h == sorted(h)
    assert sol.plan == [pr.task.action_name(a) for a in sol.skeleton]
