"""The centre-of-mass stability block: Jacobian, and level-1 towers that the
independent validator (hybrid.validation) finds statically stable."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hybrid.lgp.level1.solve import Level1Options, solve_end_state
from hybrid.lgp.level1.stability import StabilityBlock
from hybrid.lgp.level1.starts import random_start
from hybrid.objectives.tower import TowerObjective
from hybrid.validation import check_configuration

from .helpers import board, cyl, fd_jacobian, structure, table

# a tall tower on single posts, a shared board, and posts on a wide board:
# every region kind (disc, capsule, rectangle) appears
TALL = {"c1": ("target",), "b1": ("c1",), "c2": ("b1",), "c3": ("b1",), "b2": ("c2", "c3"),
        "c4": ("b2",), "b3": ("c4",), "k1": ("target",)}


def _geo():
    bodies = [table(), cyl("c1", 0), board("b1", 0.12, 0.6, 1), cyl("c2", 2), cyl("c3", 3),
              board("b2", 0.4, 0.5, 4, yaw=0.2), cyl("c4", 5), board("b3", 0.3, 0.65, 6),
              board("k1", 0.3, 0.3, 7)]
    return {b.name: b for b in bodies}


def test_all_region_kinds_present_and_jacobian_matches_fd():
    nlp = TowerObjective().build(structure(TALL), _geo())
    blk = [b for b in nlp.blocks if isinstance(b, StabilityBlock)]
    assert len(blk) == 1 and set(blk[0].kind.tolist()) == {0, 1, 2}
    rng = np.random.default_rng(4)
    for _ in range(4):
        x = random_start(nlp.space, rng)
        np.testing.assert_allclose(nlp.evaluate(x)[1].toarray(), fd_jacobian(nlp, x), atol=3e-6, rtol=1e-5)


ROOT = Path(__file__).resolve().parents[2]
# a 12-object tower found by MCTS on tower-12-s0 whose level-1 optimum under the
# paper's psi alone balances 9 objects 6 cm beside a 5 cm post
PLAN = ["(pick c2 side)", "(place-post-on-table c2 target)", "(pick b3 side)",
        "(place-board-on-post b3 c2)", "(pick c3 side)", "(place-post-on-board c3 b3)",
        "(pick c5 side)", "(place-post-on-table c5 target)", "(pick c4 side)",
        "(place-post-on-board c4 b3)", "(pick b4 side)", "(place-board-on-post b4 c3)",
        "(pick b1 side)", "(place-board-on-post b1 c5)", "(pick b2 side)",
        "(place-board-on-post b2 c4)", "(pick c7 side)", "(place-post-on-board c7 b2)",
        "(pick b5 side)", "(place-board-on-post b5 c7)", "(pick c6 side)",
        "(place-post-on-board c6 b2)", "(pick c1 side)", "(place-post-on-board c1 b4)"]


@pytest.mark.parametrize("stability", [True, False])
def test_level1_tower_is_statically_stable_only_with_the_block(stability):
    import hybrid
    from hybrid.lgp.level1.geometry import geometry_from_scene

    pr = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-12-s0.pddl",
                     scene=ROOT / "geometry/tower-12-s0.yaml")
    s = pr.task.init
    for a in PLAN:
        s = pr.task.successor(s, pr.task.action_index(a))
    res = solve_end_state(pr.task.kinematics(s), geometry_from_scene(pr.scene),
                          TowerObjective(stability=stability), Level1Options())
    assert res.feasible, res.status
    poses = {**{n: np.r_[o.position, o.quaternion] for n, o in pr.scene.objects.items()}, **res.poses}
    reasons, info = check_configuration(pr.scene, poses)
    unstable = [r for r in reasons if "not statically stable" in r]
    if stability:
        assert reasons == [], reasons
        assert info["min_stability_margin_m"] >= 1e-3
    else:
        assert unstable, "expected the paper's psi alone to leave this tower unbalanced"
