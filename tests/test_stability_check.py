"""The validator's stability test on hand-built configurations with known answers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hybrid.validation import check_configuration
from hybrid.world import ObjectSpec

I = np.array([1.0, 0, 0, 0])


def scene(**objs):
    return SimpleNamespace(objects={n: ObjectSpec(n, *spec[:2], np.array(spec[2], float), I, fixed=spec[3])
                                    for n, spec in objs.items()})


TABLE = ("box", (1.0, 1.0, 0.04), [0, 0, 0.58], True)  # top at 0.6


def cyl(x, y):
    return ("cylinder", (0.05, 0.2), [x, y, 0.7], False)


def board(x, y, sx=0.4, sy=0.1):
    return ("box", (sx, sy, 0.02), [x, y, 0.81], False)


def poses(sc):
    return {n: np.r_[o.position, o.quaternion] for n, o in sc.objects.items()}


def test_board_on_two_posts_is_stable():
    sc = scene(t=TABLE, c1=cyl(-0.15, 0), c2=cyl(0.15, 0), b=board(0, 0))
    reasons, info = check_configuration(sc, poses(sc))
    assert reasons == []
    assert sorted(info["supports"]["b"]) == ["c1", "c2"]


def test_board_balanced_on_the_edge_of_one_post_is_unstable():
    sc = scene(t=TABLE, c1=cyl(-0.15, 0), b=board(0, 0))
    reasons, _ = check_configuration(sc, poses(sc))
    assert any(r.startswith("b is not statically stable") for r in reasons)


def test_centred_board_on_one_post_is_stable():
    sc = scene(t=TABLE, c1=cyl(0, 0), b=board(0.02, 0))
    assert check_configuration(sc, poses(sc))[0] == []


def test_floating_and_penetrating():
    sc = scene(t=TABLE, c1=cyl(0, 0), b=board(0, 0))
    p = poses(sc)
    p["b"][2] += 0.03
    assert any("floats" in r for r in check_configuration(sc, p)[0])
    p["b"][2] -= 0.04
    assert any("interpenetrate" in r for r in check_configuration(sc, p)[0])
