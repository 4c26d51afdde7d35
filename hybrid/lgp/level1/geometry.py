"""The geometry an objective needs: per-object footprint, height and pose.

Why a small type of its own: objectives and level 1 only need upright prisms
(box, cylinder, cup) and their initial poses; reading them once from a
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

BOX = 0
CYLINDER = 1  # rotationally symmetric footprint (cylinders, cups): no yaw DOF
SHAPE_CODES = {"box": BOX, "cylinder": CYLINDER, "cup": CYLINDER}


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
        return Body(name, "box", 0.5 * sx, 0.5 * sy, sz, tuple(map(float, position)), yaw, fixed)

    @staticmethod
    def cylinder(name: str, radius: float, height: float, position=(0.0, 0.0, 0.0),
                 fixed: bool = False, shape: str = "cylinder") -> Body:
        return Body(name, shape, radius, radius, height, tuple(map(float, position)), 0.0, fixed)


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
        size = [float(v) for v in obj.size]
        pos = tuple(float(v) for v in np.asarray(obj.position, float).ravel()[:3])
        fixed = bool(getattr(obj, "fixed", False))
        if shape == "box":
            out[name] = Body.box(name, size[0], size[1], size[2], pos, _yaw_of(obj), fixed)
        else:
            out[name] = Body.cylinder(name, size[0], size[1], pos, fixed, shape=shape)
    return out
