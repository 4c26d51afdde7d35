"""Scene files: YAML -> validated :class:`Scene` (objects + robot).

A scene file holds the geometry that the PDDL problem leaves out::

    robot: default                 # geometry/robots/default.yaml, a path, or an inline robot
    objects:
      side:   {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0, 0.58], fixed: true}
      c1:     {shape: cylinder, size: [0.05, 0.2], position: [-1.0, 0.3, 0.7], yaw: 0.4}

Conventions (documented once, used everywhere): ``position`` is the centre of the
shape; box ``size`` is the FULL extent (sx, sy, sz); cylinder and cup ``size`` is
(radius, height), sphere ``size`` (radius); a bin (an open box) has outer ``size``
(sx, sy, sz) and ``wall`` thickness, a cup (an open cylinder) outer (radius, height)
and ``wall`` thickness; a mesh has ``file`` (relative to the scene file)
and ``scale``, and its position is the centre of its bounding box; orientation is ``yaw`` (about world z) or ``quaternion``
(w, x, y, z), never both. Pieces stand upright; an object resting on a supporter
has centre z = supporter top + own height / 2.

Why pydantic plus a second YAML pass: pydantic gives precise field paths
(``objects.c1.size``) and the composed YAML node tree gives the line of that
field, so every error names file, line and field. Physical checks (objects
floating or interpenetrating at the start) run after the schema check because
they need whole-scene geometry.

Limits (a scene file is untrusted input that reaches C++ geometry code):

- every number is strict (``true`` is not 1.0, ``'no'`` is not false) and finite,
  and every length, coordinate and angle is within :data:`MAX_MAGNITUDE` (1e4 m):
  fcl crashes the process (segmentation fault) on 1e200-sized shapes, and no
  manipulation scene is 10 km across;
- a scene file is at most :data:`MAX_SCENE_BYTES` (4 MiB), and with a problem at
  most 1 MiB + 2 KiB per problem object (:func:`scene_byte_limit`): PyYAML is slow
  (an 8 MB file takes 90 s), and a scene holds at most the problem's objects;
- YAML aliases may expand to at most :data:`MAX_ALIAS_NODES` nodes (a 1.5 KB
  "billion laughs" file would otherwise expand to billions) and nesting is at
  most :data:`MAX_DEPTH` deep (the composer recurses once per level);
- with a task, the cheap name checks (scene objects vs problem objects) run
  before any geometry, and the support check is near-linear (an xy grid of
  supporters, not all pairs), so a 100k-object scene is refused or checked in
  seconds.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    StrictBool,
    StrictStr,
    ValidationError,
    model_validator,
)

from hybrid.errors import SceneError
from hybrid.world.rotations import quat_to_matrix, rpy_to_matrix

SHAPES = ("box", "cylinder", "cup", "sphere", "bin", "mesh")
JOINT_TYPES = ("fixed", "revolute", "prismatic", "planar", "free")
JOINT_DOFS = {"fixed": 0, "revolute": 1, "prismatic": 1, "planar": 3, "free": 6}
ROBOTS_DIR = Path(__file__).resolve().parents[2] / "geometry" / "robots"

#: tolerance (m) for "rests on" and "interpenetrates" at load time
CONTACT_TOL = 2e-3
#: bound (m, rad) on every number of a scene or robot file: fcl segfaults on huge shapes
MAX_MAGNITUDE = 1e4
#: nodes that YAML aliases may add when expanded (the "billion laughs" guard)
MAX_ALIAS_NODES = 100_000
#: nesting depth of YAML collections (the composer recurses once per level)
MAX_DEPTH = 64
#: bytes of a scene file (see :func:`scene_byte_limit`: less with a small problem)
MAX_SCENE_BYTES = 4 * 2**20
SCENE_BYTES_BASE = 2**20
SCENE_BYTES_PER_OBJECT = 2048

#: a strict (no bool, no string), finite, bounded number
FiniteFloat = Annotated[float, Strict(), Field(allow_inf_nan=False, ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]

# ----------------------------------------------------------------------------- schema


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _FieldError(ValueError):
    """A whole-model check that knows which sub-field is wrong (pydantic would
    report the model's location only)."""

    def __init__(self, field: str | int, message: str) -> None:
        super().__init__(message)
        self.field = field


#: m: a bin's wall and floor thickness when the scene gives none
BIN_WALL = 0.01
#: m: a cup's wall and floor thickness when the scene gives none
CUP_WALL = 0.008
#: convex segments of a cup's wall (a regular polygon's sides between the inner and
#: outer circle: the parts lie inside the closed cylinder, the cavity is the inner
#: circle's inscribed polygon)
CUP_SEGMENTS = 12
_SIZE_WANT = {"box": (3, "(sx, sy, sz) full sizes"), "bin": (3, "(sx, sy, sz) full outer sizes"),
              "sphere": (1, "(radius)"), "cylinder": (2, "(radius, height)"), "cup": (2, "(radius, height)")}


def _check_size(shape: str, size: list[float]) -> None:
    want, what = _SIZE_WANT.get(shape, (2, "(radius, height)"))
    if len(size) != want:
        raise _FieldError("size", f"a {shape} needs {want} numbers {what}, got {len(size)}")
    for v in size:
        if not v > 0:
            raise _FieldError("size", f"sizes must be positive and finite, got {v}")


class OriginModel(_Model):
    xyz: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.0, 0.0, 0.0)
    rpy: tuple[FiniteFloat, FiniteFloat, FiniteFloat] | None = None
    quaternion: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat] | None = None

    @model_validator(mode="after")
    def _one_rotation(self) -> OriginModel:
        if self.rpy is not None and self.quaternion is not None:
            raise ValueError("give rpy or quaternion, not both")
        if self.quaternion is not None and math.hypot(*self.quaternion) < 1e-9:
            raise _FieldError("quaternion", "quaternion must be non-zero")
        return self


class ShapeModel(_Model):
    shape: Literal["box", "cylinder", "cup"]
    size: list[FiniteFloat]
    origin: OriginModel = OriginModel()
    color: tuple[FiniteFloat, ...] | None = None

    @model_validator(mode="after")
    def _size(self) -> ShapeModel:
        _check_size(self.shape, self.size)
        return self


class JointModel(_Model):
    name: StrictStr
    type: Literal["fixed", "revolute", "prismatic", "planar", "free"]
    parent: StrictStr = "world"
    axis: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.0, 0.0, 1.0)
    origin: OriginModel = OriginModel()
    limits: list[tuple[FiniteFloat, FiniteFloat]] | None = None
    home: list[FiniteFloat] | None = None
    # per DOF: the largest speed (m/s or rad/s) and acceleration (m/s^2, rad/s^2) the
    # drive allows; they time the path (hybrid.motion.timing), they do not shape it
    velocity: list[FiniteFloat] | None = None
    acceleration: list[FiniteFloat] | None = None
    shapes: list[ShapeModel] = []

    @model_validator(mode="after")
    def _consistent(self) -> JointModel:
        n = JOINT_DOFS[self.type]
        for key in ("velocity", "acceleration"):
            vals = getattr(self, key)
            if vals is not None:
                if len(vals) != n:
                    raise _FieldError(key, f"a {self.type} joint has {n} DOFs, {key} has {len(vals)} values")
                if any(v <= 0 for v in vals):
                    raise _FieldError(key, f"{key} limits must be positive, got {list(vals)}")
        if math.sqrt(sum(a * a for a in self.axis)) < 1e-9:
            raise _FieldError("axis", "axis must be non-zero")
        if self.limits is not None:
            if len(self.limits) != n:
                raise _FieldError("limits", f"a {self.type} joint has {n} DOFs, limits has {len(self.limits)} pairs")
            for i, (lo, hi) in enumerate(self.limits):
                if lo > hi:
                    raise _FieldError("limits", f"inverted limits for DOF {i}: lower {lo} > upper {hi}")
        if self.home is not None:
            if len(self.home) != n:
                raise _FieldError("home", f"a {self.type} joint has {n} DOFs, home has {len(self.home)} values")
            if self.limits is not None:
                for i, (h, (lo, hi)) in enumerate(zip(self.home, self.limits)):
                    if not lo <= h <= hi:
                        raise _FieldError("home", f"home {h} of DOF {i} is outside the limits [{lo}, {hi}]")
        return self


class RobotModel(_Model):
    name: StrictStr = "robot"
    joints: list[JointModel]
    gripper: StrictStr
    # the frames whose shapes may touch the object the gripper holds (the fingers or
    # pad that make the grasp); every other link must stay clear of it
    grasp_contact: list[StrictStr] | None = None

    @model_validator(mode="after")
    def _tree(self) -> RobotModel:
        seen = {"world"}
        for j in self.joints:
            if j.name in seen:
                raise ValueError(f"duplicate joint/frame name '{j.name}'")
            if j.parent not in seen:
                raise ValueError(
                    f"joint '{j.name}': parent '{j.parent}' is not 'world' or an earlier joint"
                )
            seen.add(j.name)
        if self.gripper not in seen - {"world"}:
            raise ValueError(f"gripper '{self.gripper}' is not one of the joints")
        for f in self.grasp_contact or ():
            if f not in seen - {"world"}:
                raise ValueError(f"grasp_contact '{f}' is not one of the joints")
        return self


class ObjectModel(_Model):
    shape: Literal["box", "cylinder", "cup", "sphere", "bin", "mesh"]
    size: list[FiniteFloat] | None = None  # every shape but mesh (a mesh's size is its file's)
    position: tuple[FiniteFloat, FiniteFloat, FiniteFloat]
    yaw: FiniteFloat | None = None
    quaternion: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat] | None = None
    fixed: StrictBool = False
    color: tuple[FiniteFloat, ...] | None = None
    # bin, cup: wall and floor thickness (m)
    wall: FiniteFloat | None = None
    # mesh: the file (obj, stl, glb, ply; relative to the scene file), a uniform scale
    # (0.001 for a file in mm) and how it is collided: its convex hull, or a convex
    # decomposition (several hulls, for a non-convex shape; needs the 'mesh' extra)
    file: StrictStr | None = None
    scale: FiniteFloat = 1.0
    collision: Literal["hull", "decomposition"] = "hull"
    # the grasps the planner may use on it, in the order tried (hybrid.motion.grasps);
    # None: a top grasp, or side grasps where something overhangs the top
    grasps: list[Literal["top", "side", "side+x", "side-x", "side+y", "side-y"]] | None = None

    @model_validator(mode="after")
    def _valid(self) -> ObjectModel:
        if self.shape == "mesh":
            if self.file is None:
                raise _FieldError("file", "a mesh object needs 'file' (an obj, stl, glb or ply file "
                                  "relative to the scene file)")
            if self.size is not None:
                raise _FieldError("size", "a mesh's size is its file's: give 'scale' instead")
            if not self.scale > 0:
                raise _FieldError("scale", f"scale must be positive, got {self.scale}")
        else:
            if self.size is None:
                raise _FieldError("size", f"required field is missing: a {self.shape} needs 'size' {_SIZE_WANT[self.shape][1]}")
            _check_size(self.shape, self.size)
            for key in ("file", "collision"):
                if key in self.model_fields_set:
                    raise _FieldError(key, f"'{key}' is for shape: mesh only")
        if self.wall is not None and self.shape not in ("bin", "cup"):
            raise _FieldError("wall", "'wall' is for shape: bin or cup only")
        if self.shape == "cup":
            assert self.size is not None
            w = CUP_WALL if self.wall is None else self.wall
            if not (0 < w < self.size[0] and w < self.size[1]):
                raise _FieldError("wall" if self.wall is not None else "size",
                                  f"a cup's wall ({w} m) must be positive and less than its radius "
                                  f"and its height (size {list(self.size)})")
        if self.shape == "bin":
            assert self.size is not None
            w = BIN_WALL if self.wall is None else self.wall
            if not (0 < w and 2 * w < min(self.size[0], self.size[1]) and w < self.size[2]):
                raise _FieldError("wall" if self.wall is not None else "size",
                                  f"a bin's wall ({w} m) must be positive, less than half its width "
                                  f"and less than its height (size {list(self.size)})")
        if self.yaw is not None and self.quaternion is not None:
            raise ValueError("give yaw or quaternion, not both")
        if self.grasps is not None and not self.grasps:
            raise _FieldError("grasps", "grasps names at least one of top, side, side+x, side-x, side+y, side-y")
        if self.quaternion is not None and math.hypot(*self.quaternion) < 1e-9:
            raise _FieldError("quaternion", "quaternion must be non-zero")
        if self.color is not None and (len(self.color) not in (3, 4) or not all(0 <= c <= 1 for c in self.color)):
            raise _FieldError("color", "color is 3 or 4 numbers in [0, 1]")
        return self


class SceneModel(_Model):
    robot: StrictStr | dict[str, Any] = "default"  # a name/path, or an inline robot (validated apart)
    objects: dict[str, ObjectModel]


# ----------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Origin:
    """A rigid transform: rotation R (3, 3) and translation t (3,)."""

    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @staticmethod
    def from_model(m: OriginModel) -> Origin:
        if m.quaternion is not None:
            R = quat_to_matrix(np.array(m.quaternion))
        elif m.rpy is not None:
            R = rpy_to_matrix(np.array(m.rpy))
        else:
            R = np.eye(3)
        return Origin(R, np.array(m.xyz, dtype=float))


@dataclass(frozen=True, eq=False)
class ShapeSpec:
    """A collision/visual shape attached to a frame at a local origin.

    ``convex`` (a URDF link's collision mesh, collided by its convex hull): the
    ``origin`` is the hull's oriented bounding box (centre and axes), ``size`` that
    box's full extents and ``vertices`` (V, 3) / ``faces`` (F, 3) the hull in the
    box's frame. Why the box: every consumer that culls or estimates contact with
    oriented boxes (KOMO's separating-axis test, bounding radii) reads a convex
    shape as a box with no special case, and fcl gets the exact hull."""

    shape: str
    size: tuple[float, ...]
    origin: Origin = field(default_factory=Origin)
    color: tuple[float, ...] = (0.5, 0.5, 0.5, 1.0)
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


@dataclass(frozen=True)
class JointSpec:
    """One joint = one frame (named like the joint) with its parent and shapes."""

    name: str
    type: str
    parent: str
    axis: np.ndarray
    origin: Origin
    limits: np.ndarray  # (dofs, 2)
    home: np.ndarray  # (dofs,)
    shapes: tuple[ShapeSpec, ...] = ()
    velocity: np.ndarray | None = None  # (dofs,) m/s or rad/s; None: DEFAULT_VELOCITY
    acceleration: np.ndarray | None = None  # (dofs,); None: DEFAULT_ACCELERATION
    # the drive's own name of a 1-DOF joint when the frame is named otherwise (a URDF
    # joint, whose frame takes its child link's name): what a trajectory export names
    dof_label: str | None = None

    def speed_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and acceleration limit per DOF, the documented defaults where not given."""
        kinds = _DOF_KINDS[self.type]
        v = self.velocity if self.velocity is not None else np.array([DEFAULT_VELOCITY[k] for k in kinds])
        a = self.acceleration if self.acceleration is not None else np.array([DEFAULT_ACCELERATION[k] for k in kinds])
        return np.asarray(v, float), np.asarray(a, float)

    @property
    def dofs(self) -> int:
        return JOINT_DOFS[self.type]


@dataclass(frozen=True)
class RobotSpec:
    name: str
    joints: tuple[JointSpec, ...]
    gripper: str
    path: Path | None = None
    grasp_contact: tuple[str, ...] = ()  # frames that may touch the held object (default: the gripper)
    # frame pairs never checked against each other (an SRDF's disabled collisions), besides
    # the adjacent pairs every consumer excludes
    disabled_pairs: frozenset[frozenset[str]] = frozenset()
    # m: how far below the object's top face the gripper frame sits in a top grasp (0 for a
    # pad that holds the top face; a two-finger hand reaches down so the pads hold the sides)
    grasp_depth: float = 0.0
    # m between the open fingers, which close along the gripper frame's y axis (a two-finger
    # hand: hybrid.motion.grasps constrains their roll and refuses wider objects); None: a pad
    grasp_width: float | None = None

    @property
    def contact_frames(self) -> tuple[str, ...]:
        return self.grasp_contact or (self.gripper,)

    @property
    def n(self) -> int:
        return sum(j.dofs for j in self.joints)

    def home(self) -> np.ndarray:
        return np.concatenate([j.home for j in self.joints]) if self.joints else np.zeros(0)


# Drive limits when a robot file gives none: a slow, safe arm (a Panda's joints allow
# 2.2-2.6 rad/s and 10-20 rad/s^2; its base, were it mobile, ~1 m/s).
DEFAULT_VELOCITY = {"linear": 0.5, "angular": 1.0}  # m/s, rad/s
DEFAULT_ACCELERATION = {"linear": 1.0, "angular": 2.0}  # m/s^2, rad/s^2
_DOF_KINDS = {"fixed": (), "revolute": ("angular",), "prismatic": ("linear",),
              "planar": ("linear", "linear", "angular"), "free": ("linear",) * 3 + ("angular",) * 3}


def _default_limits(jtype: str) -> np.ndarray:
    big = 10.0
    if jtype == "revolute":
        return np.array([[-np.pi, np.pi]])
    if jtype == "prismatic":
        return np.array([[-big, big]])
    if jtype == "planar":
        return np.array([[-big, big], [-big, big], [-np.pi, np.pi]])
    if jtype == "free":
        return np.array([[-big, big]] * 3 + [[-2 * np.pi, 2 * np.pi]] * 3)
    return np.zeros((0, 2))


def _robot_from_model(m: RobotModel, path: Path | None) -> RobotSpec:
    joints = []
    for j in m.joints:
        axis = np.array(j.axis, dtype=float)
        lim = np.array(j.limits, dtype=float).reshape(-1, 2) if j.limits is not None else _default_limits(j.type)
        home = np.array(j.home, dtype=float) if j.home is not None else np.clip(np.zeros(JOINT_DOFS[j.type]), lim[:, 0], lim[:, 1])
        shapes = tuple(
            ShapeSpec(s.shape, tuple(s.size), Origin.from_model(s.origin), _rgba(s.color, (0.3, 0.3, 0.35)))
            for s in j.shapes
        )
        joints.append(
            JointSpec(j.name, j.type, j.parent, axis / np.linalg.norm(axis), Origin.from_model(j.origin), lim, home,
                      shapes, _array_or_none(j.velocity), _array_or_none(j.acceleration))
        )
    return RobotSpec(m.name, tuple(joints), m.gripper, path, tuple(m.grasp_contact or ()))


def _array_or_none(v: list[float] | None) -> np.ndarray | None:
    return None if v is None else np.asarray(v, float)


def _rgba(c: tuple[float, ...] | None, default: tuple[float, ...]) -> tuple[float, ...]:
    c = tuple(c) if c is not None else default
    return c if len(c) == 4 else (*c, 1.0)


ROUND = ("cylinder", "cup")  # round footprint, size (radius, height)


@dataclass(frozen=True)
class ObjectSpec:
    """One object of the scene; names match PDDL objects.

    Every object is collided as :meth:`parts`, convex shapes in its own frame: one
    primitive for a box, cylinder or sphere; a bin's floor and four walls (an open
    box: what is placed inside rests on the floor, the walls are collided); a cup's
    floor disc and its wall as :data:`CUP_SEGMENTS` convex segments (an open
    cylinder, :func:`cup_parts`); a mesh's convex hull, or the pieces of its convex
    decomposition. ``top_z`` and ``half_xy`` describe the surface things rest on: a
    container's floor inside its walls, not its rim; nothing rests on a sphere."""

    name: str
    shape: str
    size: tuple[float, ...]
    position: np.ndarray
    quaternion: np.ndarray  # (w, x, y, z)
    fixed: bool = False
    color: tuple[float, ...] = (0.7, 0.7, 0.7, 1.0)
    wall: float = 0.0  # bin, cup: wall and floor thickness
    # mesh: the convex parts (hull or decomposition) in the object's frame, whose origin is
    # the centre of the mesh's bounding box; ``mesh`` (vertices, faces) what is drawn
    convex: tuple[ShapeSpec, ...] = ()
    mesh: tuple[np.ndarray, np.ndarray] | None = None
    file: Path | None = None
    grasps: tuple[str, ...] | None = None  # declared grasp names (hybrid.motion.grasps), None: automatic

    @property
    def rotation(self) -> np.ndarray:
        return quat_to_matrix(self.quaternion)

    @property
    def yaw(self) -> float:
        R = self.rotation
        return float(np.arctan2(R[1, 0], R[0, 0]))

    @property
    def extents(self) -> np.ndarray:
        """Full extents of the object's bounding box in its own frame."""
        if self.shape in ("box", "bin"):
            return np.array(self.size, float)
        if self.shape == "sphere":
            return np.full(3, 2 * self.size[0])
        if self.shape == "mesh":
            V = self.hull_vertices
            return V.max(axis=0) - V.min(axis=0)
        r, h = self.size
        return np.array([2 * r, 2 * r, h])

    @property
    def hull_vertices(self) -> np.ndarray:
        """(V, 3) vertices of the convex parts in the object's frame (mesh objects)."""
        return np.concatenate([np.asarray(p.vertices, float) + p.origin.t for p in self.convex])

    @property
    def height(self) -> float:
        """Vertical extent of the (possibly tilted) shape."""
        R = self.rotation
        if self.shape in ("box", "bin"):
            return float(np.abs(R[2, :]) @ np.array(self.size))
        if self.shape == "sphere":
            return 2.0 * self.size[0]
        if self.shape == "mesh":
            z = self.hull_vertices @ R[2]
            return float(z.max() - z.min())
        r, h = self.size
        c = abs(R[2, 2])
        return float(c * h + 2 * r * math.sqrt(max(0.0, 1 - c * c)))

    @property
    def half_xy(self) -> tuple[float, float]:
        """Support-area half extents in the object's own frame (a container's floor
        inside its walls; a mesh's bounding box)."""
        if self.shape == "box":
            return (self.size[0] / 2, self.size[1] / 2)
        if self.shape == "bin":
            return (self.size[0] / 2 - self.wall, self.size[1] / 2 - self.wall)
        if self.shape == "cup":
            return (self.size[0] - self.wall, self.size[0] - self.wall)
        if self.shape == "mesh":
            e = self.extents
            return (float(e[0]) / 2, float(e[1]) / 2)
        return (self.size[0], self.size[0])

    @property
    def top_z(self) -> float:
        """Height of the surface things rest on (a container's floor, not its rim)."""
        if self.shape in ("bin", "cup"):
            return float(self.position[2] - self.height / 2 + self.wall)
        return float(self.position[2] + self.height / 2)

    @property
    def bottom_z(self) -> float:
        return float(self.position[2] - self.height / 2)

    @property
    def radius(self) -> float:
        """Bounding circle radius in xy (upright object)."""
        if self.shape in ("box", "bin", "mesh"):
            e = self.extents
            return float(math.hypot(e[0] / 2, e[1] / 2))
        return self.size[0]

    def parts(self) -> tuple[ShapeSpec, ...]:
        """The convex shapes the object is collided as, in its own frame (the first
        is the one things rest on)."""
        if self.shape == "mesh":
            return self.convex
        if self.shape == "bin":
            return bin_parts(self.size, self.wall, self.color)
        if self.shape == "cup":
            return cup_parts(self.size, self.wall, self.color)
        return (ShapeSpec(self.shape, self.size, Origin(), self.color),)

    def shape_spec(self) -> ShapeSpec:
        """The one shape of a single-part object (see :meth:`parts` for all)."""
        parts = self.parts()
        if len(parts) != 1:
            raise ValueError(f"'{self.name}' ({self.shape}) has {len(parts)} parts: use parts()")
        return parts[0]


def bin_parts(size: tuple[float, ...], wall: float, color: tuple[float, ...] = (0.5, 0.5, 0.5, 1.0)
              ) -> tuple[ShapeSpec, ...]:
    """An open box of outer ``size`` (sx, sy, sz): floor (first), then the walls at
    +-y (full length) and +-x (between them), all ``wall`` thick."""
    sx, sy, sz = size
    hw = sz - wall  # wall height above the floor
    zw = -sz / 2 + wall + hw / 2
    out = [ShapeSpec("box", (sx, sy, wall), Origin(t=np.array([0.0, 0.0, -sz / 2 + wall / 2])), color)]
    for sgn in (1.0, -1.0):
        out.append(ShapeSpec("box", (sx, wall, hw), Origin(t=np.array([0.0, sgn * (sy - wall) / 2, zw])), color))
    for sgn in (1.0, -1.0):
        out.append(ShapeSpec("box", (wall, sy - 2 * wall, hw),
                             Origin(t=np.array([sgn * (sx - wall) / 2, 0.0, zw])), color))
    return tuple(out)


@functools.lru_cache(maxsize=256)
def cup_parts(size: tuple[float, ...], wall: float, color: tuple[float, ...] = (0.5, 0.5, 0.5, 1.0),
              segments: int = CUP_SEGMENTS) -> tuple[ShapeSpec, ...]:
    """An open cylinder of outer ``size`` (radius, height): the floor disc (first, a
    cylinder ``wall`` thick), then the wall above it as ``segments`` convex prisms,
    each between two angles with its corners on the inner (radius - wall) and outer
    circle. Why a polygon and not one ring: fcl's signed distance is exact only for
    convex shapes; with the corners on both circles every part lies inside the
    closed cylinder (what is outside keeps its distance to it, or more) and the
    cavity is the inner circle's inscribed polygon (what is inside comes no closer
    than to that circle's chords). Cached: the parts of a cup are asked for on
    every collision query; their arrays are shared and read only."""
    r, h = float(size[0]), float(size[1])
    w = float(wall)
    ri, hw = r - w, h - w  # inner radius; the wall's height above the floor
    out = [ShapeSpec("cylinder", (r, w), Origin(t=np.array([0.0, 0.0, -h / 2 + w / 2])), color)]
    a = math.pi / segments  # half the angle of a segment
    c, s = math.cos(a), math.sin(a)
    x0, x1, y1 = ri * c, r * c, r * s  # the segment's bounding box in its frame (mid-angle along x)
    # corners: inner pair, outer pair, at the bottom (z -) and top (z +), about the box centre
    xy = np.array([[ri * c, -ri * s], [ri * c, ri * s], [r * c, -r * s], [r * c, r * s]])
    xy -= np.array([(x0 + x1) / 2, 0.0])
    V = np.concatenate([np.c_[xy, np.full(4, -hw / 2)], np.c_[xy, np.full(4, hw / 2)]])
    F = _hull_faces(V)
    zw = -h / 2 + w + hw / 2
    for k in range(segments):
        m = (2 * k + 1) * a
        R = np.array([[math.cos(m), -math.sin(m), 0.0], [math.sin(m), math.cos(m), 0.0], [0.0, 0.0, 1.0]])
        t = R @ np.array([(x0 + x1) / 2, 0.0, zw])
        out.append(ShapeSpec("convex", (x1 - x0, 2 * y1, hw), Origin(R=R, t=t), color, vertices=V, faces=F))
    return tuple(out)


def _hull_faces(V: np.ndarray) -> np.ndarray:
    """Triangles of the convex hull of points V, wound outward (fcl.Convex wants
    its faces' normals pointing out)."""
    from scipy.spatial import ConvexHull

    F = np.asarray(ConvexHull(V).simplices, np.int64)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    out = np.einsum("fi,fi->f", n, V[F].mean(axis=1) - V.mean(axis=0)) > 0
    return np.where(out[:, None], F, F[:, ::-1])


@dataclass(frozen=True, repr=False)
class Scene:
    objects: dict[str, ObjectSpec]
    robot: RobotSpec
    path: Path | None = None

    def __repr__(self) -> str:
        name = self.path.name if self.path is not None else "scene"
        fixed = sum(o.fixed for o in self.objects.values())
        return (f"Scene({name}: {len(self.objects)} objects ({fixed} fixed), "
                f"robot {self.robot.name} with {self.robot.n} DOFs)")

    def supporter_of(self, name: str, tol: float = CONTACT_TOL) -> str | None:
        """The object `name` rests on at the start (highest top under its centre), if any."""
        return _supporter(self.objects[name], self.objects, tol)

    @property
    def movable(self) -> list[str]:
        return [n for n, o in self.objects.items() if not o.fixed]


# ----------------------------------------------------------------------------- YAML


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader whose composer refuses nesting deeper than :data:`MAX_DEPTH`.

    Why here and not after: the composer recurses once per level, so 100k nested
    ``[`` end in a RecursionError before any later check could run."""

    def __init__(self, stream: str, path: Path | None) -> None:
        super().__init__(stream)
        self._depth = 0
        self._path = path

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise SceneError(f"YAML nested deeper than {MAX_DEPTH} levels",
                                 file=self._path, line=mark.line + 1, column=mark.column + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 (PyYAML) reads 1e-3 and 1e300 as *strings* (it wants a dot); pydantic's lax
# mode used to turn them back into numbers, strict numbers would refuse them. Read
# them as the numbers every user means (YAML 1.2's float syntax).
_BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _line_map(root: Any, path: Path | None = None) -> dict[tuple, int]:
    """Field path -> 1-based line of its value, from the composed YAML node tree.

    Also rejects duplicate keys, which ``yaml.safe_load`` would silently merge
    (a second ``c1:`` would replace the first object without a word), and alias
    expansion beyond :data:`MAX_ALIAS_NODES` nodes: a node reached a second time
    (through an alias) is walked again, since its fields have a line per use, but
    each such visit is counted, so a "billion laughs" file stops after the budget
    instead of growing without bound. Iterative (an explicit stack), so depth is
    no recursion concern here."""
    out: dict[tuple, int] = {}
    if root is None:
        return out
    seen_nodes: set[int] = set()
    expanded = 0
    stack: list[tuple[Any, tuple, bool]] = [(root, (), False)]
    while stack:
        node, path_, aliased = stack.pop()
        if aliased or id(node) in seen_nodes:
            aliased = True
            expanded += 1
            if expanded > MAX_ALIAS_NODES:
                raise SceneError(f"YAML aliases expand to more than {MAX_ALIAS_NODES} nodes "
                                 "(an alias bomb?); write the values out instead",
                                 file=path, line=node.start_mark.line + 1,
                                 field=_field_name(path_) or None)
        else:
            seen_nodes.add(id(node))
        out.setdefault(path_, node.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for k, _ in node.value:
                if not isinstance(k, yaml.ScalarNode):
                    raise SceneError("a mapping key must be a plain name, not a collection",
                                     file=path, line=k.start_mark.line + 1,
                                     field=_field_name(path_) or None)
                if k.value in seen:
                    raise SceneError(
                        f"duplicate key '{k.value}' (first on line {seen[k.value]})",
                        file=path, line=k.start_mark.line + 1, field=_field_name(path_ + (k.value,)),
                    )
                seen[k.value] = k.start_mark.line + 1
            for k, v in reversed(node.value):
                out[path_ + (k.value,)] = k.start_mark.line + 1
                stack.append((v, path_ + (k.value,), aliased))
        elif isinstance(node, yaml.SequenceNode):
            for i, v in reversed(list(enumerate(node.value))):
                stack.append((v, path_ + (i,), aliased))
    return out


def _field_name(loc: tuple) -> str:
    s = ""
    for p in loc:
        if isinstance(p, int):
            s += f"[{p}]"
        else:
            s += ("." if s else "") + str(p)
    return s


def scene_byte_limit(task: Any = None) -> int:
    """The largest scene file read: :data:`MAX_SCENE_BYTES`, and with a task
    :data:`SCENE_BYTES_BASE` + :data:`SCENE_BYTES_PER_OBJECT` per problem object if
    that is less. Why: PyYAML reads about 0.1 MB/s here, so an 8 MB scene of 100k
    objects took 90 s to be told that it does not match a 6-object problem; a scene
    holds at most the problem's objects, at about 0.1 KB each."""
    if task is None:
        return MAX_SCENE_BYTES
    objects = getattr(task, "objects", task)
    try:
        n = len(objects)
    except TypeError:
        return MAX_SCENE_BYTES
    return min(MAX_SCENE_BYTES, SCENE_BYTES_BASE + SCENE_BYTES_PER_OBJECT * n)


def _read_yaml(path: Path, limit: int = 0) -> tuple[Any, dict[tuple, int]]:
    limit = limit or MAX_SCENE_BYTES
    try:
        size = path.stat().st_size
        if size > limit and path.is_file():
            raise SceneError(f"file is {size / 2**20:.2f} MiB; scene and robot files over "
                             f"{limit / 2**20:.2f} MiB are refused here (about 0.1 KB per object "
                             "is typical; the limit grows with the problem's objects)", file=path)
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError("scene file not found", file=path) from None
    except IsADirectoryError:
        raise SceneError("scene path is a directory, expected a YAML file", file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read scene file: {exc}", file=path) from None
    loader = _BoundedLoader(text, path)
    try:
        root = loader.get_single_node()
        lines = _line_map(root, path)  # (first: it bounds what construction expands)
        data = loader.construct_document(root) if root is not None else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        col = mark.column + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SceneError(f"not valid YAML: {problem}", file=path, line=line, column=col) from None
    except RecursionError:  # (the depth bound should make this unreachable)
        raise SceneError(f"YAML nested too deeply (more than {MAX_DEPTH} levels)", file=path) from None
    finally:
        loader.dispose()
    return data, lines


def _validation_error(exc: ValidationError, path: Path, lines: dict[tuple, int], prefix: tuple = ()) -> SceneError:
    err = exc.errors()[0]
    loc = tuple(err["loc"])
    cause = (err.get("ctx") or {}).get("error")
    if isinstance(cause, _FieldError):
        loc = loc + (cause.field,)
    msg = err["msg"]
    msg = msg.removeprefix("Value error, ")
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):
        msg = f"too few values: item {loc[-1]} is missing"
        loc = loc[:-1]
    elif err["type"] == "missing":
        msg = "required field is missing"
    elif err["type"] == "extra_forbidden":
        msg = "unknown field"
    elif err["type"] == "literal_error":
        msg = f"{msg}, got {err.get('input')!r}"
    elif err["type"] in ("less_than_equal", "greater_than_equal"):
        msg = (f"{msg}, got {err.get('input')!r} (every length, coordinate and angle of a scene "
               f"is within +-{MAX_MAGNITUDE:g}: hybrid.world.scene.MAX_MAGNITUDE)")
    elif err["type"] in ("float_type", "bool_type", "string_type", "finite_number"):
        msg = f"{msg}, got {err.get('input')!r}"
    line = None
    full = prefix + loc
    for k in range(len(full), -1, -1):
        if full[:k] in lines:
            line = lines[full[:k]]
            break
    return SceneError(msg, file=path, line=line, field=_field_name(prefix + loc) or None)


def load_robot(name_or_path: str | Path, base_dir: Path | None = None,
               referrer: tuple[Path, int | None] | None = None) -> RobotSpec:
    """A robot by name (``geometry/robots/<name>.yaml``) or by path (relative to
    base_dir). ``referrer`` (scene file, line) is where an unknown name is reported."""
    p = Path(name_or_path)
    if p.suffix not in (".yaml", ".yml"):
        p = ROBOTS_DIR / f"{name_or_path}.yaml"
    elif not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    if not p.exists():
        known = sorted(x.stem for x in ROBOTS_DIR.glob("*.yaml"))
        where = referrer or (p, None)
        raise SceneError(f"unknown robot '{name_or_path}' ({p} does not exist); known: {', '.join(known)} "
                         "(or a .yaml path)", file=where[0], line=where[1], field="robot")
    data, lines = _read_yaml(p)
    from hybrid.world import urdf

    if urdf.is_urdf_entry(data):
        return urdf.load_entry(data, p, lines)
    if not isinstance(data, dict):
        raise SceneError("a robot file is a YAML mapping with 'joints' and 'gripper' "
                         "(or a robot entry with 'urdf')", file=p)
    try:
        model = RobotModel.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(exc, p, lines) from None
    return _robot_from_model(model, p)


def load_scene(path: str | Path, task: Any = None) -> Scene:
    """Read, validate and (with ``task``) cross-check a scene file.

    ``task`` is anything with ``objects: Mapping[name, type]`` (the symbolic
    Task) or a plain mapping. Every task object must have geometry unless the task
    exposes ``geometric_objects`` (then only those), and every scene object must
    be a task object or fixed (an obstacle). Raises :class:`SceneError` with file, line and field.
    """
    path = Path(path)
    data, lines = _read_yaml(path, scene_byte_limit(task))
    if not isinstance(data, dict):
        raise SceneError("a scene file is a YAML mapping with 'objects' (and optionally 'robot')", file=path, line=1)
    try:
        model = SceneModel.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(exc, path, lines) from None

    if isinstance(model.robot, str):
        robot = load_robot(model.robot, base_dir=path.parent, referrer=(path, lines.get(("robot",))))
    elif "urdf" in model.robot:  # a URDF robot entry, over the known robot it names
        from hybrid.world import urdf

        entry, _known = urdf.merged_entry(model.robot, ROBOTS_DIR, (path, lines.get(("robot",))))
        robot = urdf.load_entry(entry, path, lines, prefix=("robot",))
    else:
        try:
            robot_model = RobotModel.model_validate(model.robot)
        except ValidationError as exc:
            raise _validation_error(exc, path, lines, prefix=("robot",)) from None
        robot = _robot_from_model(robot_model, path)

    objects: dict[str, ObjectSpec] = {}
    for name, o in model.objects.items():
        if o.quaternion is not None:
            q = np.array(o.quaternion, dtype=float)
            q = q / np.linalg.norm(q)
        else:
            yaw = o.yaw or 0.0
            q = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        default = (0.45, 0.35, 0.25) if o.fixed else (0.8, 0.6, 0.2)
        color = _rgba(o.color, default)
        extra: dict[str, Any] = {}
        if o.shape == "bin":
            extra["wall"] = BIN_WALL if o.wall is None else float(o.wall)
        if o.shape == "cup":
            extra["wall"] = CUP_WALL if o.wall is None else float(o.wall)
        if o.shape == "mesh":
            from hybrid.world.meshes import load_mesh_object

            assert o.file is not None
            extra = load_mesh_object(path, o.file, o.scale, o.collision, color,
                                     line=lines.get(("objects", name, "file")), field=f"objects.{name}.file")
        size = tuple(float(s) for s in o.size) if o.size is not None else ()
        if o.grasps is not None:
            extra["grasps"] = tuple(o.grasps)
        objects[name] = ObjectSpec(name, o.shape, size, np.array(o.position, dtype=float), q, o.fixed, color,
                                   **extra)
    reserved = {j.name for j in robot.joints} | {"world", "manip"}
    for name in objects:
        if name in reserved:
            field_ = ("objects", name)
            raise SceneError(f"object name '{name}' is taken by a robot frame (reserved: {', '.join(sorted(reserved))})",
                             file=path, line=lines.get(field_), field=_field_name(field_))
    scene = Scene(objects, robot, path)
    if task is not None:  # names first: cheap, and the usual mistake
        _check_names(scene, task)
    _check_physics(scene, lines)
    if task is not None:
        check_against_task(scene, task)
    return scene


# ----------------------------------------------------------------------------- checks


def _inside_support(o: ObjectSpec, s: ObjectSpec, tol: float, reach: float = 0.0) -> bool:
    """Is o's centre (xy) within s's support area grown by ``reach``, in s's frame?"""
    if s.shape == "sphere":  # nothing rests on a ball
        return False
    d = s.rotation.T @ (o.position - s.position)
    hx, hy = s.half_xy
    if s.shape not in ROUND:
        return abs(d[0]) <= hx + reach + tol and abs(d[1]) <= hy + reach + tol
    return math.hypot(d[0], d[1]) <= hx + reach + tol


def rests_on(o: ObjectSpec, s: ObjectSpec, tol: float = CONTACT_TOL) -> bool:
    """o's bottom touches s's top and their footprints can overlap (o's footprint
    taken as its bounding circle: a board on two posts rests on both)."""
    return abs(o.bottom_z - s.top_z) <= tol and _inside_support(o, s, tol, reach=o.radius)


def _supporter(o: ObjectSpec, objects: Mapping[str, ObjectSpec], tol: float,
               candidates: Any = None) -> str | None:
    """What o rests on: prefer a supporter under its centre, then the highest.
    ``candidates`` (names) narrows the search (a :class:`_SupportGrid` query)."""
    pool = objects if candidates is None else candidates
    cands = [n for n in pool if n != o.name and rests_on(o, objects[n], tol)]
    if not cands:
        return None
    return max(cands, key=lambda n: (_inside_support(o, objects[n], tol), objects[n].top_z, n))


class _SupportGrid:
    """Supporters bucketed by the xy cells their footprint covers, so finding what
    an object rests on looks at its neighbours, not at every object (all pairs took
    hours on a 100k-object scene).

    Why it finds every supporter :func:`rests_on` would: for a supporter turned
    about z only, the points whose offset passes :func:`_inside_support` lie within
    its bounding circle (``radius``) grown by sqrt(2) x (the resting object's reach,
    its own ``radius``, + tol); the supporter is stored in every cell of its circle
    grown by tol and an object queries every cell within 1.5 x (reach + tol). Tilted supporters (the
    test is then a slanted prism) and ones covering too many cells go to a list
    that every query includes."""

    MAX_CELLS = 4096  # per object; bigger ones (a floor) are checked by every query

    def __init__(self, objects: Mapping[str, ObjectSpec], tol: float) -> None:
        radii = sorted(o.radius for o in objects.values()) or [1.0]
        self.cell = max(4 * radii[len(radii) // 2], 1e-3)
        self.tol = tol
        self.always: list[str] = []
        self.cells: dict[tuple[int, int], list[str]] = {}
        for n, o in objects.items():
            R = o.rotation
            if abs(R[2, 2]) < 1 - 1e-9:  # not upright
                self.always.append(n)
                continue
            box = self._range(o.position, o.radius + tol)
            if (box[1] - box[0] + 1) * (box[3] - box[2] + 1) > self.MAX_CELLS:
                self.always.append(n)
                continue
            for i in range(box[0], box[1] + 1):
                for j in range(box[2], box[3] + 1):
                    self.cells.setdefault((i, j), []).append(n)

    def _range(self, c: np.ndarray, r: float) -> tuple[int, int, int, int]:
        c0, c1 = float(c[0]), float(c[1])
        return (math.floor((c0 - r) / self.cell), math.floor((c0 + r) / self.cell),
                math.floor((c1 - r) / self.cell), math.floor((c1 + r) / self.cell))

    def near(self, o: ObjectSpec) -> list[str]:
        # a box supporter's area grown by a square reach: its corner is sqrt(2) x reach out
        box = self._range(o.position, 1.5 * (o.radius + self.tol))
        out: dict[str, None] = dict.fromkeys(self.always)
        if (box[1] - box[0] + 1) * (box[3] - box[2] + 1) > self.MAX_CELLS:
            return list(self.cells_all())
        for i in range(box[0], box[1] + 1):
            for j in range(box[2], box[3] + 1):
                out.update(dict.fromkeys(self.cells.get((i, j), ())))
        return list(out)

    def cells_all(self) -> dict[str, None]:
        out: dict[str, None] = dict.fromkeys(self.always)
        for names in self.cells.values():
            out.update(dict.fromkeys(names))
        return out


def _check_physics(scene: Scene, lines: dict[tuple, int]) -> None:
    objs = scene.objects
    grid = _SupportGrid(objs, CONTACT_TOL)
    for name, o in objs.items():
        if o.fixed:
            continue
        if _supporter(o, objs, CONTACT_TOL, grid.near(o)) is None:
            below = [s for n, s in objs.items() if n != name and _inside_support(o, s, CONTACT_TOL, o.radius)
                     and s.top_z <= o.bottom_z + CONTACT_TOL]
            hint = f"; nearest top below is {max(below, key=lambda s: s.top_z).name} at z={max(s.top_z for s in below):.4g}" if below else ""
            field_ = ("objects", name, "position")
            raise SceneError(
                f"'{name}' floats: its bottom is at z={o.bottom_z:.4g} and it rests on nothing{hint}",
                file=scene.path, line=lines.get(field_), field=_field_name(field_),
            )
    from hybrid.world.collision import scene_penetrations  # fcl only when needed

    for a, b, depth in scene_penetrations(scene, tol=CONTACT_TOL):
        field_ = ("objects", b, "position")
        raise SceneError(
            f"'{b}' interpenetrates '{a}' by {depth:.4g} m at the start",
            file=scene.path, line=lines.get(field_), field=_field_name(field_),
        )


def check_against_task(scene: Scene, task: Any) -> None:
    """Every geometric PDDL object has geometry; every movable scene object is a PDDL
    object (a fixed one that is not is an obstacle);
    with a symbolic Task, every initial support fact holds in the geometry."""
    _check_names(scene, task)
    kinematics, init = getattr(task, "kinematics", None), getattr(task, "init", None)
    if callable(kinematics) and init is not None:
        ks = kinematics(init)
        for x, ys in sorted(ks.supports.items()):
            for y in ys:
                if x in scene.objects and y in scene.objects and not rests_on(scene.objects[x], scene.objects[y]):
                    o, s = scene.objects[x], scene.objects[y]
                    raise SceneError(
                        f"the problem says '{x}' is on '{y}', but in the scene its bottom is at "
                        f"z={o.bottom_z:.4g} and the top of '{y}' at z={s.top_z:.4g}"
                        + (" (not above it in x, y)" if abs(o.bottom_z - s.top_z) <= CONTACT_TOL else ""),
                        file=scene.path, field=f"objects.{x}.position",
                    )


def _check_names(scene: Scene, task: Any) -> None:
    """Scene objects vs problem objects, by name only: run before any geometry, so a
    scene for the wrong problem is refused at once, however large."""
    objects = getattr(task, "objects", task)
    if not isinstance(objects, Mapping):
        objects = {str(o): None for o in objects}
    names = {str(n) for n in objects}
    geometric = getattr(task, "geometric_objects", None)
    need = {str(n) for n in geometric} if geometric is not None else names
    missing = sorted(need - set(scene.objects))
    if missing:
        raise SceneError(
            f"PDDL object(s) without geometry: {', '.join(missing)}", file=scene.path, field="objects"
        )
    # a fixed scene object the problem does not name is an obstacle: collided, never moved
    extra = sorted(n for n in set(scene.objects) - names if not scene.objects[n].fixed)
    if extra:
        raise SceneError(
            f"scene object(s) not in the PDDL problem: {', '.join(extra)} (an obstacle the plan "
            "never moves is given 'fixed: true'; an object the plan moves must be a PDDL object)",
            file=scene.path, field=f"objects.{extra[0]}",
        )
    abstract = sorted(set(getattr(task, "abstract_objects", ())) & set(scene.objects))
    if abstract:
        raise SceneError(
            f"object(s) {', '.join(abstract)} are of a type the domain declares abstract "
            "(';; hybrid: abstract'): they have no geometry", file=scene.path, field=f"objects.{abstract[0]}",
        )
