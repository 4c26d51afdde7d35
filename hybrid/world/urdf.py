"""Robots from URDF files: the robot entry of a scene, read into a :class:`RobotSpec`.

A robot entry (a scene's ``robot:`` mapping, or a file ``geometry/robots/<name>.yaml``
with an ``urdf`` key, whose fields a scene's entry overrides)::

    robot:
      urdf: panda                      # a known robot (geometry/robots/panda.yaml) or a .urdf path
      base: {fixed: [0.0, 0.0, 0.6, 0.0]}   # x, y, z, yaw of the URDF's root link; or planar-lift
      gripper: panda_hand_tcp          # the frame that grasps: z along the approach
      grasp_contact: [panda_hand, panda_leftfinger, panda_rightfinger]
      grasp_depth: 0.015               # m of the gripper frame below the top face in a grasp
      grasp_width: 0.08                # m between the open fingers, which close along the gripper's y
      home: {panda_joint4: -2.3}       # per URDF joint (defaults: 0 clipped to the limits)
      locked: {panda_finger_joint1: 0.04}   # joints held at a value (mimic joints follow)
      acceleration: {panda_joint1: 15}      # rad/s^2 or m/s^2 per joint (default below)
      srdf: panda.srdf                 # its disabled collision pairs are never checked

Frames are named like the URDF *links* (the gripper, the grasp contact and the
reported poses ``robot/<link>`` name links), one per joint as in every robot of
:mod:`hybrid.world.scene`; a joint's limits and velocity come from its ``<limit>``;
URDFs carry no acceleration, so it is the entry's or :data:`DEFAULT_URDF_ACCELERATION`.
Collision geometry: boxes and cylinders as they are, spheres and meshes (resolved
relative to the URDF, or ``package://NAME/...`` from a folder NAME above it or an
installed description package) as convex hulls.

Why a base in the scene and not in the URDF: the same arm is fixed on a table in
one scene and drives on the default robot's planar base and lift in another
(``base: planar-lift``, so level 3's lift-traverse-lower start applies to it).

Every problem (a missing file, malformed XML, a mesh that cannot be found, an
unsupported joint type, a gripper that names no link) is one :class:`SceneError`
with the file, the line where known and the element.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import StrictStr, ValidationError

from hybrid.errors import SceneError
from hybrid.world.rotations import rot_z

#: rad/s^2 (revolute) and m/s^2 (prismatic) when neither the URDF (which has no such
#: field) nor the entry gives one: a Panda allows 7.5-20 rad/s^2, a UR5 ~ 3 rad/s^2
DEFAULT_URDF_ACCELERATION = {"angular": 3.0, "linear": 1.0}
#: the default velocity when a URDF's <limit> gives none (or 0)
DEFAULT_URDF_VELOCITY = {"angular": 1.0, "linear": 0.5}
#: the planar base and lift of ``base: planar-lift`` (as the default robot's)
LIFT_LIMITS = (0.0, 2.5)
EXTRA_HINT = 'pip install -e ".[robots]"  (or: pip install "hybrid[robots]")'
SUPPORTED_JOINTS = ("fixed", "revolute", "continuous", "prismatic")


def _entry_model():
    """The pydantic model of a robot entry (built lazily: scene.py imports this module)."""
    from pydantic import PositiveFloat

    from hybrid.world.scene import FiniteFloat, OriginModel, _Model

    class FixedBase(_Model):
        fixed: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]

    class LiftBase(_Model):
        # home of the base: x, y, yaw and the lift height (of the URDF's root link)
        planar_lift: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat]

    class Entry(_Model):
        urdf: StrictStr
        name: StrictStr | None = None
        base: Literal["planar-lift"] | FixedBase | LiftBase | None = None
        gripper: StrictStr
        gripper_origin: OriginModel | None = None  # a new frame 'gripper' at this pose in that link
        grasp_contact: list[StrictStr] | None = None
        grasp_depth: FiniteFloat = 0.0
        grasp_width: PositiveFloat | None = None  # None: a pad, no fingers (any roll, any width)
        home: dict[str, FiniteFloat] = {}
        locked: dict[str, FiniteFloat] = {}
        acceleration: dict[str, FiniteFloat] = {}
        srdf: StrictStr | None = None

    return Entry


def is_urdf_entry(data: Any) -> bool:
    return isinstance(data, dict) and "urdf" in data


def _normalize(data: dict) -> dict:
    out = dict(data)
    b = out.get("base")
    if isinstance(b, dict) and "planar-lift" in b:
        out["base"] = {"planar_lift": b["planar-lift"], **{k: v for k, v in b.items() if k != "planar-lift"}}
    return out


def merged_entry(data: dict, robots_dir: Path, where: tuple[Path, int | None]) -> tuple[dict, Path]:
    """A scene's entry on top of the known robot it names (``urdf: panda`` ->
    ``geometry/robots/panda.yaml``); relative paths stay relative to their own file."""
    name = data["urdf"]
    if isinstance(name, str) and not name.endswith(".urdf") and "/" not in name:
        known = robots_dir / f"{name}.yaml"
        if not known.exists():
            names = sorted(p.stem for p in robots_dir.glob("*.yaml"))
            raise SceneError(f"unknown robot '{name}'; known: {', '.join(names)} (or a .urdf path)",
                             file=where[0], line=where[1], field="robot.urdf")
        from hybrid.world.scene import _read_yaml

        base, _ = _read_yaml(known)
        if not isinstance(base, dict) or "urdf" not in base:
            raise SceneError("a robot entry needs 'urdf'", file=known)
        return {**base, **{k: v for k, v in data.items() if k != "urdf"}}, known
    return dict(data), where[0]


def load_entry(data: dict, path: Path, lines: dict | None = None, prefix: tuple = ()) -> Any:
    """Validate a robot entry (``path``: the file it was written in) and read its URDF."""
    from hybrid.world.scene import _validation_error

    try:
        entry = _entry_model().model_validate(_normalize(data))
    except ValidationError as exc:
        raise _validation_error(exc, path, lines or {}, prefix=prefix) from None
    return robot_from_urdf(entry, path, field=".".join(str(p) for p in prefix) or "robot")


# ----------------------------------------------------------------------------- files


def _package_dir(package: str) -> Path | None:
    """An installed description package's data folder (example-robot-data ships its
    URDFs under cmeel.prefix/share/<package>)."""
    try:
        dist = importlib.metadata.distribution(package)
    except importlib.metadata.PackageNotFoundError:
        return None
    p = Path(str(dist.locate_file(f"cmeel.prefix/share/{package}")))
    return p if p.is_dir() else None


def resolve(ref: str, relative_to: Path, file: Path, element: str) -> Path:
    """A file named in a robot entry or a URDF: ``package://NAME/rest`` (a folder NAME
    above ``relative_to``, else an installed package NAME), ``file://``, or a path."""
    if ref.startswith("package://"):
        pkg, _, rest = ref[len("package://"):].partition("/")
        for d in [relative_to, *relative_to.parents]:
            if d.name == pkg:
                return d / rest
        root = _package_dir(pkg)
        if root is None:
            hint = (f"; it comes with the robots extra: {EXTRA_HINT}" if pkg == "example-robot-data"
                    else f"; no folder '{pkg}' above {relative_to} and no installed package '{pkg}'")
            raise SceneError(f"{element}: cannot resolve '{ref}'{hint}", file=file)
        return root / rest
    ref = ref.removeprefix("file://")
    p = Path(ref)
    return p if p.is_absolute() else relative_to / p


def _element_lines(text: str) -> dict[str, int]:
    """'link NAME' / 'joint NAME' -> line (yourdfpy keeps no positions)."""
    out: dict[str, int] = {}
    for m in re.finditer(r"<(link|joint)\s[^>]*?name\s*=\s*[\"']([^\"']+)[\"']", text):
        out.setdefault(f"{m.group(1)} {m.group(2)}", text.count("\n", 0, m.start()) + 1)
    return out


def _origin(T: Any) -> tuple[np.ndarray, np.ndarray]:
    T = np.eye(4) if T is None else np.asarray(T, float)
    return T[:3, :3].copy(), T[:3, 3].copy()


# ----------------------------------------------------------------------------- geometry


def convex_shape(vertices: np.ndarray, R: np.ndarray, t: np.ndarray, color: tuple[float, ...]) -> Any:
    """A convex-hull :class:`ShapeSpec` of points given in a frame at (R, t) of its link:
    the hull re-expressed in its oriented bounding box, which becomes the origin."""
    import trimesh

    from hybrid.world.scene import Origin, ShapeSpec

    hull = trimesh.convex.convex_hull(np.asarray(vertices, float))
    obb = hull.bounding_box_oriented
    B = np.asarray(obb.primitive.transform, float)
    ext = np.maximum(np.asarray(obb.primitive.extents, float), 1e-6)
    Rb, tb = B[:3, :3], B[:3, 3]
    if np.linalg.det(Rb) < 0:
        Rb = Rb.copy()
        Rb[:, 2] *= -1
    local = (np.asarray(hull.vertices, float) - tb) @ Rb
    faces = np.asarray(hull.faces, np.int64)
    return ShapeSpec("convex", tuple(float(e) for e in ext), Origin(R @ Rb, R @ tb + t), color, local, faces)


def _link_shapes(link: Any, urdf_path: Path, lines: dict[str, int]) -> tuple:
    import trimesh

    from hybrid.world.scene import Origin, ShapeSpec

    color = (0.85, 0.85, 0.88, 1.0)
    out = []
    for k, col in enumerate(link.collisions or ()):
        R, t = _origin(col.origin)
        g = col.geometry
        where = f"link '{link.name}', collision {k}"
        line = lines.get(f"link {link.name}")
        if g is None:
            continue
        if g.box is not None:
            out.append(ShapeSpec("box", tuple(float(v) for v in g.box.size), Origin(R, t), color))
        elif g.cylinder is not None:
            out.append(ShapeSpec("cylinder", (float(g.cylinder.radius), float(g.cylinder.length)), Origin(R, t), color))
        elif g.sphere is not None:
            ico = trimesh.creation.icosphere(subdivisions=2, radius=float(g.sphere.radius))
            out.append(convex_shape(ico.vertices, R, t, color))
        elif g.mesh is not None:
            f = resolve(g.mesh.filename, urdf_path.parent, urdf_path, where)
            if not f.is_file():
                raise SceneError(f"{where}: mesh file '{g.mesh.filename}' not found ({f})", file=urdf_path,
                                 line=line, field=f"link.{link.name}")
            try:
                mesh = trimesh.load(str(f), force="mesh")
                V = np.asarray(mesh.vertices, dtype=np.float64)  # type: ignore[attr-defined]
            except Exception as exc:  # trimesh raises many types for a bad file
                raise SceneError(f"{where}: cannot read mesh '{f}': {exc}", file=urdf_path, line=line,
                                 field=f"link.{link.name}") from None
            if len(V) < 4 or not np.all(np.isfinite(V)):
                raise SceneError(f"{where}: mesh '{f}' has no volume (fewer than 4 finite vertices)",
                                 file=urdf_path, line=line, field=f"link.{link.name}")
            if g.mesh.scale is not None:
                V = V * np.broadcast_to(np.asarray(g.mesh.scale, float), (3,))
            try:
                out.append(convex_shape(V, R, t, color))
            except Exception as exc:  # qhull: flat or degenerate point sets
                raise SceneError(f"{where}: mesh '{f}' has no convex hull with volume ({exc})",
                                 file=urdf_path, line=line, field=f"link.{link.name}") from None
    return tuple(out)


# ----------------------------------------------------------------------------- the robot


def _read_urdf(path: Path, file: Path, field: str) -> Any:
    try:
        import yourdfpy
    except ImportError:
        raise SceneError(f"a URDF robot needs the robots extra: {EXTRA_HINT}", file=file, field=field) from None
    if not path.is_file():
        raise SceneError(f"URDF file not found: {path}", file=file, field=field)
    import xml.etree.ElementTree as ET

    try:  # strictly first: yourdfpy's parser silently "recovers" from broken XML
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        line, col = getattr(exc, "position", (None, None))
        raise SceneError(f"malformed URDF: {exc.msg if hasattr(exc, 'msg') else exc}", file=path,
                         line=line, column=None if col is None else col + 1) from None
    except OSError as exc:
        raise SceneError(f"cannot read URDF: {exc}", file=path) from None
    if root.tag != "robot":
        raise SceneError(f"malformed URDF: the root element is <{root.tag}>, expected <robot>", file=path, line=1)
    try:
        u = yourdfpy.URDF.load(str(path), build_scene_graph=False, build_collision_scene_graph=False,
                               load_meshes=False, load_collision_meshes=False)
    except Exception as exc:  # lxml / yourdfpy errors of every kind: malformed input
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SceneError(f"malformed URDF: {msg}", file=path) from None
    if u is None or u.robot is None or not u.robot.links:
        raise SceneError("malformed URDF: no <robot> with links", file=path)
    return u.robot


def _srdf_pairs(path: Path, file: Path) -> frozenset[frozenset[str]]:
    import xml.etree.ElementTree as ET

    if not path.is_file():
        raise SceneError(f"SRDF file not found: {path}", file=file, field="robot.srdf")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SceneError(f"malformed SRDF: {exc}", file=path) from None
    return frozenset(frozenset((e.get("link1", ""), e.get("link2", "")))
                     for e in root.iter("disable_collisions"))


def robot_from_urdf(entry: Any, entry_file: Path, field: str = "robot") -> Any:
    """The :class:`RobotSpec` of a validated robot entry (see the module)."""
    from hybrid.world.scene import JointSpec, Origin, RobotSpec

    upath = resolve(entry.urdf, entry_file.parent, entry_file, f"{field}.urdf")
    robot = _read_urdf(upath, entry_file, f"{field}.urdf")
    text = upath.read_text(encoding="utf-8", errors="replace")
    lines = _element_lines(text)
    links = {lk.name: lk for lk in robot.links}
    joints = list(robot.joints or ())
    child_of = {j.child: j for j in joints}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise SceneError(f"joint '{j.name}' names link '{end}', which the URDF lacks",
                                 file=upath, line=lines.get(f"joint {j.name}"), field=f"joint.{j.name}")
        if j.type not in SUPPORTED_JOINTS:
            raise SceneError(f"joint '{j.name}': type '{j.type}' is not supported "
                             f"({', '.join(SUPPORTED_JOINTS)})", file=upath,
                             line=lines.get(f"joint {j.name}"), field=f"joint.{j.name}")
    roots = [n for n in links if n not in child_of]
    if len(roots) != 1:
        raise SceneError(f"a URDF robot is one tree with one root link, found roots {roots}", file=upath)
    by_name = {j.name: j for j in joints}
    for key in ("home", "locked", "acceleration"):
        for jn in getattr(entry, key):
            if jn not in by_name:
                raise SceneError(f"{key}: '{jn}' is not a joint of {upath.name}", file=entry_file,
                                 field=f"{field}.{key}.{jn}")
    locked = dict(entry.locked)
    for j in joints:  # mimic joints follow their (locked) leader
        if j.mimic is not None and j.name not in locked:
            lead = j.mimic.joint
            if lead not in locked:
                raise SceneError(f"joint '{j.name}' mimics '{lead}', which is not locked (only locked "
                                 "joints may be mimicked: add it to 'locked')", file=upath,
                                 line=lines.get(f"joint {j.name}"), field=f"joint.{j.name}")
            locked[j.name] = float(j.mimic.multiplier if j.mimic.multiplier is not None else 1.0) * locked[lead] \
                + float(j.mimic.offset or 0.0)

    specs: list[Any] = []
    mount = "world"
    base = entry.base
    root = roots[0]
    root_R, root_t = np.eye(3), np.zeros(3)
    if base == "planar-lift" or hasattr(base, "planar_lift"):
        hx, hy, hyaw, hz = base.planar_lift if hasattr(base, "planar_lift") else (0.0, 0.0, 0.0, 0.6)
        # no shape of its own: the arm's root link is the body the lift carries (a column
        # under it would sweep through the tables the base drives between, as the default
        # robot's abstraction has none)
        # named "base" and "lift" unless the URDF has links of those names (frame names are unique)
        bn, ln = ("base" if "base" not in links else "mount_base"), ("lift" if "lift" not in links else "mount_lift")
        specs.append(JointSpec(bn, "planar", "world", np.array([0.0, 0.0, 1.0]), Origin(),
                               np.array([[-3.0, 3.0], [-3.0, 3.0], [-math.pi, math.pi]]), np.array([hx, hy, hyaw])))
        specs.append(JointSpec(ln, "prismatic", bn, np.array([0.0, 0.0, 1.0]), Origin(),
                               np.array([LIFT_LIMITS]), np.array([hz])))
        mount = ln
    elif base is not None:
        x, y, z, yaw = base.fixed
        root_R, root_t = rot_z(np.array([yaw]))[0], np.array([x, y, z])
    specs.append(JointSpec(root, "fixed", mount, np.array([0.0, 0.0, 1.0]), Origin(root_R, root_t),
                           np.zeros((0, 2)), np.zeros(0), _link_shapes(links[root], upath, lines)))
    # breadth-first from the root: parents before children
    children: dict[str, list[Any]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    queue = [root]
    while queue:
        parent = queue.pop(0)
        for j in children.get(parent, ()):
            queue.append(j.child)
            specs.append(_joint_spec(j, entry, locked, links[j.child], upath, lines))
    names = {s.name for s in specs}
    gripper = entry.gripper
    if gripper not in names:
        raise SceneError(f"gripper '{gripper}' is not a link of {upath.name}", file=entry_file,
                         field=f"{field}.gripper")
    if entry.gripper_origin is not None:
        specs.append(JointSpec("gripper", "fixed", gripper, np.array([0.0, 0.0, 1.0]),
                               Origin.from_model(entry.gripper_origin), np.zeros((0, 2)), np.zeros(0)))
        gripper = "gripper"
    for f in entry.grasp_contact or ():
        if f not in names:
            raise SceneError(f"grasp_contact '{f}' is not a link of {upath.name}", file=entry_file,
                             field=f"{field}.grasp_contact")
    disabled: frozenset[frozenset[str]] = frozenset()
    if entry.srdf:
        disabled = _srdf_pairs(resolve(entry.srdf, entry_file.parent, entry_file, f"{field}.srdf"), entry_file)
    return RobotSpec(entry.name or robot.name or upath.stem, tuple(specs), gripper, upath,
                     tuple(entry.grasp_contact or ()), disabled, float(entry.grasp_depth),
                     None if entry.grasp_width is None else float(entry.grasp_width))


def _joint_spec(j: Any, entry: Any, locked: dict[str, float], link: Any, upath: Path,
                lines: dict[str, int]) -> Any:
    from hybrid.world.rotations import axis_angle
    from hybrid.world.scene import JointSpec, Origin

    R, t = _origin(j.origin)
    axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), float)
    norm = float(np.linalg.norm(axis))
    if j.type != "fixed" and norm < 1e-9:
        raise SceneError(f"joint '{j.name}': zero axis", file=upath, line=lines.get(f"joint {j.name}"),
                         field=f"joint.{j.name}")
    axis = axis / norm if norm > 0 else np.array([0.0, 0.0, 1.0])
    shapes = _link_shapes(link, upath, lines)
    if j.type == "fixed" or j.name in locked:
        if j.type != "fixed":  # held at its value: its motion folds into the origin
            v = float(locked[j.name])
            if j.type == "prismatic":
                t = t + R @ (axis * v)
            else:
                R = R @ axis_angle(axis, np.array([v]))[0]
        return JointSpec(link.name, "fixed", j.parent, axis, Origin(R, t), np.zeros((0, 2)), np.zeros(0), shapes)
    kind = "linear" if j.type == "prismatic" else "angular"
    lim = j.limit
    if j.type == "continuous" or lim is None or (lim.lower is None and lim.upper is None):
        lo, hi = (-2 * math.pi, 2 * math.pi) if kind == "angular" else (-10.0, 10.0)
    else:
        lo, hi = float(lim.lower or 0.0), float(lim.upper or 0.0)
        if lo > hi:
            raise SceneError(f"joint '{j.name}': lower limit {lo} > upper {hi}", file=upath,
                             line=lines.get(f"joint {j.name}"), field=f"joint.{j.name}")
    vel = float(lim.velocity) if lim is not None and lim.velocity else DEFAULT_URDF_VELOCITY[kind]
    acc = float(entry.acceleration.get(j.name, DEFAULT_URDF_ACCELERATION[kind]))
    home = float(entry.home.get(j.name, np.clip(0.0, lo, hi)))
    if not lo <= home <= hi:
        raise SceneError(f"home {home} of joint '{j.name}' is outside its limits [{lo}, {hi}]",
                         file=upath, line=lines.get(f"joint {j.name}"), field=f"joint.{j.name}")
    jtype = "prismatic" if j.type == "prismatic" else "revolute"
    return JointSpec(link.name, jtype, j.parent, axis, Origin(R, t), np.array([[lo, hi]]), np.array([home]),
                     shapes, np.array([vel]), np.array([acc]), dof_label=j.name)


__all__ = ["DEFAULT_URDF_ACCELERATION", "convex_shape", "is_urdf_entry", "load_entry", "merged_entry",
           "resolve", "robot_from_urdf"]
