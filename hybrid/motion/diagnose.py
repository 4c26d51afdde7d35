"""Which constraints a KOMO solution of level 2 or 3 still violates, in words.

Why: "infeasible (stalled)" says nothing a user can act on. A side grasp that no
arm posture reaches shows up here as, say, ``collisions 0.033 at slice 1
(panda_link6 x panda_link0)``: the wrist folds into the robot's own base, so the
place is out of reach, not the solver unlucky.
"""

from __future__ import annotations

import numpy as np

from hybrid.komo.collisions import Collisions
from hybrid.komo.nlp import EQ, INEQ
from hybrid.komo.problem import KOMONLP

TOL = 1e-3  # violations below this are not reported


def violations(nlp: KOMONLP, x: np.ndarray, limit: int = 3) -> list[str]:
    """The ``limit`` most violated terms at ``x``: name, violation, slice, and for
    the collision term the pair (robot link, object or link) that violates it most."""
    phi, _ = nlp.evaluate(np.asarray(x, float))
    types = nlp.types
    P = nlp.problem
    found: list[tuple[float, str]] = []
    for term, (name, sl) in zip(P.terms, nlp.term_slices().items()):
        if term.type == EQ:
            v = np.abs(phi[sl])
        elif term.type == INEQ:
            v = np.maximum(phi[sl], 0.0)
        else:
            continue
        v = v[types[sl] == term.type]
        if not v.size or v.max() <= TOL:
            continue
        worst = int(np.argmax(v))
        t = int(term.times[worst // term.feature.dim])
        what = f"{name} {v.max():.3g} at slice {t}"
        if isinstance(term.feature, Collisions):
            pair = worst_pair(term.feature, np.asarray(x, float).reshape(P.T, P.n), t)
            if pair:
                what += f" ({pair})"
        found.append((float(v.max()), what))
    return [w for _, w in sorted(found, reverse=True)[:limit]]


def worst_pair(coll: Collisions, X: np.ndarray, t: int) -> str:
    """The pair furthest inside its margin at slice ``t``, as "a x b"."""
    tt = np.array([t])
    _, RL, cL, RO, cO, h, rows = coll.poses(X[tt], tt)
    b, kind, i, o, m = coll.pairs(RL, cL, RO, cO, h, rows)
    best, name = 0.0, ""
    names = coll.chain.names
    for q in range(b.size):  # the few candidate pairs of one slice
        d = coll.signed_distance(int(kind[q]), int(i[q]), int(o[q]), int(b[q]), RL, cL, RO, cO)
        if m[q] - d > best:
            best = float(m[q] - d)
            n1 = names[coll.link_frame[i[q]]] if kind[q] in (0, 2, 3) else coll.bodies[i[q]].name
            n2 = names[coll.link_frame[o[q]]] if kind[q] == 3 else coll.bodies[o[q]].name
            name = f"{n1} x {n2}" + (" (held)" if kind[q] in (1, 2) else "")
    return name
