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

Fingers (a robot entry with ``grasp_width``: the gap between the open fingers, which
close along the gripper frame's y axis). The hand's roll about the approach is then a
discrete choice too (:attr:`Grasp.close`): a box is held across two opposite faces, so
the fingers close along one of its axes perpendicular to the approach (a top grasp:
x or y; side+-x: y or z; side+-y: x or z), never across an edge or a diagonal; a
cylinder's side grasp closes across its diameter (the roll is free about its axis only
in a top grasp, where every roll is the same grasp); a sphere's roll is free. A choice
whose span across the fingers (plus :data:`FIT_CLEARANCE` per finger) exceeds the
opening is dropped; a declared grasp left with none is a scene error
(:func:`check_declared`). A pad (no ``grasp_width``, the default robot) has no roll and
no width: its grasps are exactly the ones above.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hybrid.world.scene import Scene

NAMES = ("top", "side+x", "side-x", "side+y", "side-y")
SIDES = NAMES[1:]
HAND_ROOM = 0.25  # m: the room a hand needs above an object's top to grasp it from above
FIT_CLEARANCE = 0.002  # m: room left between each open finger and the object it closes on
AXES = "xyz"
ROUND = ("cylinder", "cup")  # shapes whose side grasps close across the diameter
# the gripper on the +x side comes in along -x: a (in the object frame) per side
_SIDE_AXES = {"side+x": (-1.0, 0.0, 0.0), "side-x": (1.0, 0.0, 0.0),
              "side+y": (0.0, -1.0, 0.0), "side-y": (0.0, 1.0, 0.0)}


@dataclass(frozen=True)
class Grasp:
    """One grasp: its name and its approach direction in the object frame (side
    grasps) or the world (top); for a hand with fingers, ``close``: the object axis
    ("x", "y", "z") the fingers close along, or "radial" (across a cylinder's
    diameter); None: any roll (a pad, a sphere, a cylinder from the top)."""

    name: str = "top"
    close: str | None = None

    @property
    def is_top(self) -> bool:
        return self.name == "top"

    @property
    def label(self) -> str:
        """The name with the closing axis (``side-x/y``): what reports and statuses print."""
        return self.name if self.close is None else f"{self.name}/{self.close}"

    def approach_axis(self, R_obj: np.ndarray) -> int:
        """The object axis the hand comes along: x or y for side grasps, for the top
        grasp the object axis nearest the vertical (z for an upright object)."""
        if self.is_top:
            return int(np.argmax(np.abs(np.asarray(R_obj, float)[2])))
        return 0 if self.name.endswith("x") else 1

    def roll_normal(self, R_obj: np.ndarray) -> np.ndarray | None:
        """The world direction the fingers' closing axis (the gripper's y) must be
        orthogonal to, with the gripper's z along the approach: the object axis that
        is neither the approach nor the closing axis (a box), the cylinder's axis (a
        radial grasp); None when the roll is free. Orthogonality, not alignment with
        the closing axis: either finger may be on either face, one smooth row."""
        if self.close is None:
            return None
        R = np.asarray(R_obj, float)
        if self.close == "radial":
            return R[:, 2].copy()
        k = AXES.index(self.close)
        return R[:, 3 - k - self.approach_axis(R)].copy()

    def span(self, half: np.ndarray) -> float:
        """The object's extent across the fingers: along the closing axis, or the
        diameter (a radial grasp, and a free roll: with fingers only a sphere or a
        cylinder from the top has one)."""
        h = np.asarray(half, float)
        if self.close is None or self.close == "radial":
            return float(2 * h[0])
        return float(2 * h[AXES.index(self.close)])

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

    def lateral_xy(self, half: np.ndarray, width: float | None) -> tuple[float, float]:
        """The bounds on the object centre's offset along the gripper's x and y: the
        face bound of :meth:`lateral`, and across the fingers (y) no more than keeps
        the object between them with :data:`FIT_CLEARANCE` to spare."""
        lat = self.lateral(half)
        if width is None:
            return lat, lat
        room = 0.5 * (width - self.span(half)) - FIT_CLEARANCE
        return lat, max(min(lat, room), 0.0)


TOP = Grasp("top")


def finger_choices(g: Grasp, shape: str, half: np.ndarray, R_obj: np.ndarray,
                   width: float | None) -> list[Grasp]:
    """The rolls of grasp ``g`` that fit a hand whose open fingers are ``width``
    apart (None: a pad, ``g`` alone), in the order tried: for a box the two axes
    across the approach, the horizontal one first for a side grasp (closing
    vertically puts a finger under the object, into its support), the narrower first
    for the top grasp; [] when none fits."""
    if width is None:
        return [g]
    h = np.asarray(half, float)
    R = np.asarray(R_obj, float)
    room = width - 2 * FIT_CLEARANCE
    if shape == "sphere":
        return [Grasp(g.name)] if 2 * h[0] <= room else []
    if shape in ROUND and abs(R[2, 2]) > 0.9:  # an upright cylinder
        if 2 * h[0] > room:
            return []
        return [Grasp(g.name)] if g.is_top else [Grasp(g.name, "radial")]
    a = g.approach_axis(R)
    axes = [k for k in range(3) if k != a]
    if g.is_top:
        axes.sort(key=lambda k: h[k])
    else:
        axes.sort(key=lambda k: abs(R[2, k]))  # the most horizontal first
    return [Grasp(g.name, AXES[k]) for k in axes if 2 * h[k] <= room]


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
               robot_xy: np.ndarray, shape: str = "box", width: float | None = None) -> list[Grasp]:
    """The grasps of object ``o`` (at pose P[o], R[o] among the others) in the order
    tried: declared ones in their order, side grasps facing ``robot_xy`` first, each
    followed by its other rolls (:func:`finger_choices`, for a hand ``width`` wide;
    the rolls that do not fit left out). Undeclared, an object too wide for the top
    grasp gets the side grasps that fit."""
    if declared is None:
        names = list(SIDES) + ["top"] if overhung(P, R, half, o) else ["top"]
        if names == ["top"] and not finger_choices(TOP, shape, half[o], R[o], width):
            names = list(SIDES)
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
    return [c for n in ordered for c in finger_choices(Grasp(n), shape, half[o], R[o], width)]


def check_declared(scene: Scene) -> None:
    """Refuse a declared grasp that no roll fits between the robot's fingers (a
    ``side`` group: when none of its four does), one :class:`SceneError` naming the
    object, the grasp, its span and the opening: such a grasp could never be made,
    and level 2 would only report infeasible keyframes after the search."""
    from hybrid.errors import SceneError

    width = getattr(scene.robot, "grasp_width", None)
    if width is None:
        return
    for name, o in scene.objects.items():
        if o.grasps is None or o.fixed:
            continue
        shape = "box" if o.shape in ("bin", "mesh") else o.shape
        half = np.asarray(o.extents, float) / 2
        R = np.asarray(o.rotation, float)
        groups = [(n, SIDES if n == "side" else (n,)) for n in o.grasps]
        for n, members in groups:
            if any(finger_choices(Grasp(m), shape, half, R, width) for m in members):
                continue
            g = Grasp(members[0])
            a = g.approach_axis(R)
            across = " or ".join(f"{2 * half[k]:.3g} m along its {AXES[k]}" for k in range(3) if k != a)
            if shape == "sphere" or (shape in ROUND and abs(R[2, 2]) > 0.9):
                across = f"{2 * half[0]:.3g} m across"
            raise SceneError(f"grasp '{n}' of '{name}' never fits between the fingers: the object is {across}, "
                             f"wider than the robot's opening of {width:g} m (grasp_width) less "
                             f"{1000 * FIT_CLEARANCE:g} mm per finger", file=scene.path,
                             line=_line(scene.path, ("objects", name, "grasps")), field=f"objects.{name}.grasps")


def _line(path: Path | None, key: tuple) -> int | None:
    """The scene file's line of ``key`` (read again: the loaded scene keeps no line map)."""
    if path is None:
        return None
    from hybrid.world.scene import _read_yaml

    try:
        _, lines = _read_yaml(Path(path))
    except Exception:  # noqa: BLE001 - a line number is a courtesy, the message stands without it
        return None
    return lines.get(key)


def assignments(cands: Sequence[Sequence[Grasp]], limit: int = 4) -> list[tuple[Grasp, ...]]:
    """The grasp assignments level 2 tries, at most ``limit``: the k-th candidate of
    every pick that has one (its last otherwise). One pick's grasp rarely decides
    alone how another's is reached, and a product of choices would not stay finite."""
    k = min(limit, max((len(c) for c in cands), default=1))
    return [tuple(c[min(i, len(c) - 1)] for c in cands) for i in range(k)]


ALL = tuple(Grasp(name) for name in NAMES)


def infer(a_world: np.ndarray, R_obj: np.ndarray, allowed: Sequence[Grasp] = ALL,
          y_world: np.ndarray | None = None) -> Grasp:
    """The grasp whose approach is nearest the gripper's z axis ``a_world`` and,
    among its rolls, whose roll normal is most orthogonal to the fingers' closing
    axis ``y_world`` (what level 3 reads back from the keyframes)."""
    scores = []
    for g in allowed:
        s = float(g.approach(R_obj) @ np.asarray(a_world, float))
        w = g.roll_normal(R_obj)
        if y_world is not None and w is not None:
            s -= 1e-3 * abs(float(w @ np.asarray(y_world, float)))
        scores.append(s)
    return allowed[int(np.argmax(scores))]
