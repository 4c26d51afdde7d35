"""The geometry an objective needs: per-object footprint, height and pose.

Why a small type of its own: objectives and level 1 only need upright prisms
(box, cylinder, cup) and their initial poses (a sphere is its bounding cylinder, a
mesh its bounding box, a bin or a fixed cup its floor inside the walls, a movable cup
its closed cylinder: see :func:`geometry_from_scene`); reading them once from a
:class:`hybrid.world` scene into flat numbers keeps the objective code free of
scene details and lets tests build geometry by hand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybrid.errors import SceneError
from hybrid.world.scene import CUP_SEGMENTS

BOX = 0
CYLINDER = 1  # rotationally symmetric footprint (cylinders, cups): no yaw DOF
SHAPE_CODES = {"box": BOX, "cylinder": CYLINDER, "cup": CYLINDER, "sphere": CYLINDER, "bin": BOX, "mesh": BOX}
#: m: a container's (bin, fixed cup) floor area for level 1 is its inside less this on
#: every side, so that an object placed there keeps the path's collision margin
#: (hybrid.motion.skeleton.PATH_MARGIN, 0.02) from the walls, with room for the solver's slack
BIN_CLEARANCE = 0.025


@dataclass(frozen=True)
class Body:
    """One upright object: a box (half extents hx, hy) or a round one (radius r = hx = hy)."""

    name: str
    shape: str  # 'box' | 'cylinder' | 'cup'
    hx: float
    hy: float
    height: float  # full height along z
    position: tuple[float, float, float]  # centre, world frame
    yaw: float = 0.0
    fixed: bool = False
    # z from this body's centre to the scene object's (a container's body is its floor)
    centre_dz: float = 0.0
    # a container whose body is its floor: its outer (hx, hy, full height) about the scene
    # object's centre, what an object beside it must keep clear of (None: the body itself)
    outer: tuple[float, float, float] | None = None

    @property
    def code(self) -> int:
        return SHAPE_CODES[self.shape]

    @property
    def top_z(self) -> float:
        return self.position[2] + 0.5 * self.height

    @staticmethod
    def box(name: str, sx: float, sy: float, sz: float, position=(0.0, 0.0, 0.0),
            yaw: float = 0.0, fixed: bool = False) -> Body:
        """A box from its FULL sizes (the scene convention)."""
        x, y, z = map(float, position)
        return Body(name, "box", 0.5 * sx, 0.5 * sy, sz, (x, y, z), yaw, fixed)

    @staticmethod
    def cylinder(name: str, radius: float, height: float, position=(0.0, 0.0, 0.0),
                 fixed: bool = False, shape: str = "cylinder") -> Body:
        x, y, z = map(float, position)
        return Body(name, shape, radius, radius, height, (x, y, z), 0.0, fixed)


Geometry = Mapping[str, Body]


def _yaw_of(obj: Any) -> float:
    yaw = getattr(obj, "yaw", None)
    if yaw is not None:
        return float(yaw)
    q = getattr(obj, "quaternion", None)
    if q is None:
        return 0.0
    w, x, y, z = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def geometry_from_scene(scene: Any) -> dict[str, Body]:
    """Read every object of a :class:`hybrid.world` scene (``scene.objects[name]``
    with ``shape``, ``size``, ``position``, ``yaw``/``quaternion``, ``fixed``)."""
    out: dict[str, Body] = {}
    for name, obj in scene.objects.items():
        shape = str(getattr(obj, "shape", ""))
        if shape not in SHAPE_CODES:
            raise SceneError(
                f"object '{name}' has shape '{shape}'; level 1 supports {sorted(SHAPE_CODES)}",
                field=f"objects.{name}.shape",
            )
        pos = tuple(float(v) for v in np.asarray(obj.position, float).ravel()[:3])
        fixed = bool(getattr(obj, "fixed", False))
        if shape == "bin":  # things rest on its floor, kept clear of the walls
            sx, sy, sz = (float(v) for v in obj.size)
            w = float(obj.wall)
            floor = (pos[0], pos[1], pos[2] - 0.5 * sz + 0.5 * w)
            hx, hy = (max(0.5 * v - w - BIN_CLEARANCE, 1e-3) for v in (sx, sy))
            out[name] = Body(name, shape, hx, hy, w, floor, _yaw_of(obj), fixed, centre_dz=0.5 * sz - 0.5 * w,
                             outer=(0.5 * sx, 0.5 * sy, sz))
        elif shape == "cup" and fixed:  # as a bin: the floor inside the wall's inscribed polygon
            r, h = (float(v) for v in obj.size)
            w = float(obj.wall)
            floor = (pos[0], pos[1], pos[2] - 0.5 * h + 0.5 * w)
            ri = max((r - w) * math.cos(math.pi / CUP_SEGMENTS) - BIN_CLEARANCE, 1e-3)
            out[name] = Body(name, shape, ri, ri, w, floor, _yaw_of(obj), fixed, centre_dz=0.5 * h - 0.5 * w,
                             outer=(r, r, h))
        elif shape == "mesh":  # its bounding box (hybrid.world.scene.ObjectSpec.extents)
            ex, ey, ez = (float(v) for v in obj.extents)
            out[name] = Body(name, shape, 0.5 * ex, 0.5 * ey, ez, (pos[0], pos[1], pos[2]), _yaw_of(obj), fixed)
        elif shape == "sphere":  # its bounding cylinder (nothing rests on it: no supporter)
            r = float(obj.size[0])
            out[name] = Body.cylinder(name, r, 2 * r, pos, fixed, shape=shape)
        elif shape == "box":
            size = [float(v) for v in obj.size]
            out[name] = Body.box(name, size[0], size[1], size[2], pos, _yaw_of(obj), fixed)
        else:  # a cylinder; a movable cup as its closed cylinder (nothing goes into a cup that moves)
            size = [float(v) for v in obj.size]
            out[name] = Body.cylinder(name, size[0], size[1], pos, fixed, shape=shape)
    return out


def is_container(b: Body) -> bool:
    """A body that is a container's floor (a bin, a fixed cup): what rests on it rests
    *inside* it, so its floor is the outer region of the support, whatever the areas."""
    return b.outer is not None


#: relative yaws (0 .. pi/2) at which :func:`fits_inside` tries a box in a box floor
_FIT_YAWS = np.linspace(0.0, 0.5 * np.pi, 721)


def _box_margins(obj: Body, floor: Body, t: np.ndarray) -> np.ndarray:
    """Per relative yaw ``t``: the smaller room left between a box and a box floor, along
    the floor's axes (negative: it hangs over), as the support rows measure it."""
    c, s = np.abs(np.cos(t)), np.abs(np.sin(t))
    return np.minimum(floor.hx - (obj.hx * c + obj.hy * s), floor.hy - (obj.hx * s + obj.hy * c))


def fits_inside(obj: Body, floor: Body, tol: float = 1e-9) -> bool:
    """Whether ``obj``'s footprint fits inside the container floor ``floor`` at some
    yaw: the test the support rows make (a box's extent along the floor's axes is
    ``hx|cos t| + hy|sin t|``, ``hx|sin t| + hy|cos t|``), and for a round floor the
    disc itself (a box by its half diagonal). Why structurally: a footprint that fits
    at no yaw makes the end state infeasible, said at once instead of after a solve."""
    if floor.code != BOX:
        reach = obj.hx if obj.code != BOX else math.hypot(obj.hx, obj.hy)
        return reach <= floor.hx + tol
    if obj.code != BOX:
        return obj.hx <= min(floor.hx, floor.hy) + tol
    return bool((_box_margins(obj, floor, _FIT_YAWS) >= -tol).any())


def fit_yaw(obj: Body, floor: Body, yaw: float) -> float:
    """A world yaw for the box ``obj`` in the box floor ``floor``: ``yaw`` itself where
    it fits there, else the one with the most room. Why: a box turned the wrong way in
    a narrow floor starts at a stationary point of its rows (their yaw derivative is
    zero along the axes), where the solver stalls instead of turning it."""
    if obj.code != BOX or floor.code != BOX:
        return yaw
    if _box_margins(obj, floor, np.array([yaw - floor.yaw]))[0] >= 0.0:
        return yaw
    return float(floor.yaw + _FIT_YAWS[int(np.argmax(_box_margins(obj, floor, _FIT_YAWS)))])
