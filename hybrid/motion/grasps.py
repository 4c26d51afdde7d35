"""A finite set of grasps per object, and the order level 2 tries them in.

A grasp is an approach direction ``a``: the gripper frame's z axis at the grasp
(it points into the object), the gripper frame on the face the hand comes from,
``grasp_depth`` (the robot entry's) inside it. Why a finite set and not a free
orientation: the grasp is a discrete decision like the skeleton's actions (the
top of a post or its side are different ways to hold it, with different pre- and
post-grasp motions), and a local optimizer started at one never finds the other.

- ``top``: from above, a = world -z (the paper's grasp; exactly the old terms);
- ``side+x`` ... ``side-y``: horizontal, from the object frame's +x/-x/+y/-y side
  (the gripper comes from that side, a points back at the centre); for a cylinder
  these are four directions around its axis, and the first tried is the one
  facing the robot.

Which one: an object's ``grasps`` in the scene (``grasps: [side]``) lists the
allowed ones in the order tried; without it the top grasp, or, when something
overhangs the object's top within :data:`HAND_ROOM` (a shelf board above it), the
side grasps first. Level 2 keeps the first assignment whose keyframes are feasible.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

NAMES = ("top", "side+x", "side-x", "side+y", "side-y")
SIDES = NAMES[1:]
HAND_ROOM = 0.25  # m: the room a hand needs above an object's top to grasp it from above
# the gripper on the +x side comes in along -x: a (in the object frame) per side
_SIDE_AXES = {"side+x": (-1.0, 0.0, 0.0), "side-x": (1.0, 0.0, 0.0),
              "side+y": (0.0, -1.0, 0.0), "side-y": (0.0, 1.0, 0.0)}


@dataclass(frozen=True)
class Grasp:
    """One grasp: its name and its approach direction in the object frame (side
    grasps) or the world (top)."""

    name: str = "top"

    @property
    def is_top(self) -> bool:
        return self.name == "top"

    def approach(self, R_obj: np.ndarray) -> np.ndarray:
        """The approach direction in the world for an object at rotation ``R_obj``:
        straight down for the top grasp, the side's direction made horizontal."""
        if self.is_top:
            return np.array([0.0, 0.0, -1.0])
        a = np.asarray(R_obj, float) @ np.array(_SIDE_AXES[self.name])
        a[2] = 0.0
        return a / max(float(np.linalg.norm(a)), 1e-12)

    def reach(self, half: np.ndarray) -> float:
        """Distance from the object's centre to the face the hand grasps (its half
        extent along the approach)."""
        h = np.asarray(half, float)
        return float(h[2]) if self.is_top else float(np.abs(np.array(_SIDE_AXES[self.name])) @ h)

    def lateral(self, half: np.ndarray) -> float:
        """How far off the face's centre the gripper may grasp: a quarter of the
        face's smaller half-width (the old top-grasp bound for ``top``)."""
        h = np.asarray(half, float)
        if self.is_top:
            return 0.25 * float(h[:2].min())
        other = 1 if self.name.endswith("x") else 0
        return 0.25 * float(min(h[other], h[2]))


TOP = Grasp("top")


def expand(names: Sequence[str]) -> list[str]:
    """Scene names (``side`` = the four sides) as grasp names, duplicates dropped."""
    out: list[str] = []
    for n in names:
        for m in (SIDES if n == "side" else (n,)):
            if m not in NAMES:
                raise ValueError(f"unknown grasp '{m}' (expected one of top, side, {', '.join(SIDES)})")
            if m not in out:
                out.append(m)
    return out


def overhung(P: np.ndarray, R: np.ndarray, half: np.ndarray, o: int, room: float = HAND_ROOM) -> bool:
    """Whether another object is above ``o``'s top within ``room`` and over its
    footprint (its rectangle within ``o``'s radius of ``o``'s centre)."""
    top_o = P[o, 2] + half[o, 2]
    low = P[:, 2] - half[:, 2]
    rel = np.einsum("nji,nj->ni", R[:, :2, :2], P[o, :2] - P[:, :2])
    gap = np.linalg.norm(np.maximum(np.abs(rel) - half[:, :2], 0.0), axis=1)
    over = (low >= top_o - 1e-6) & (low - top_o < room) & (gap < np.linalg.norm(half[o, :2]))
    over[o] = False
    return bool(over.any())


def candidates(declared: Sequence[str] | None, P: np.ndarray, R: np.ndarray, half: np.ndarray, o: int,
               robot_xy: np.ndarray) -> list[Grasp]:
    """The grasps of object ``o`` (at pose P[o], R[o] among the others) in the order
    tried: declared ones in their order, side grasps facing ``robot_xy`` first."""
    if declared is None:
        names = list(SIDES) + ["top"] if overhung(P, R, half, o) else ["top"]
    else:
        names = expand(declared)
    d = np.asarray(robot_xy, float)[:2] - P[o, :2]
    d = d / max(float(np.linalg.norm(d)), 1e-12)
    # a side whose approach points away from the robot (the hand comes from the robot's side) first
    score = {n: -float(Grasp(n).approach(R[o])[:2] @ d) for n in SIDES}
    sides = sorted((n for n in names if n != "top"), key=lambda n: -score[n])
    ordered: list[str] = []
    for n in names:  # keep the declared place of "top" among the (re-ordered) sides
        ordered.append(n if n == "top" else sides.pop(0))
    return [Grasp(n) for n in ordered]


def assignments(cands: Sequence[Sequence[Grasp]], limit: int = 4) -> list[tuple[Grasp, ...]]:
    """The grasp assignments level 2 tries, at most ``limit``: the k-th candidate of
    every pick that has one (its last otherwise). One pick's grasp rarely decides
    alone how another's is reached, and a product of choices would not stay finite."""
    k = min(limit, max((len(c) for c in cands), default=1))
    return [tuple(c[min(i, len(c) - 1)] for c in cands) for i in range(k)]


ALL = tuple(Grasp(name) for name in NAMES)


def infer(a_world: np.ndarray, R_obj: np.ndarray, allowed: Sequence[Grasp] = ALL) -> Grasp:
    """The grasp whose approach is nearest the gripper's z axis ``a_world`` (what
    level 3 reads back from the keyframes)."""
    scores = [float(g.approach(R_obj) @ np.asarray(a_world, float)) for g in allowed]
    return allowed[int(np.argmax(scores))]
