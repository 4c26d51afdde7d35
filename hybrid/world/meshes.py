"""trimesh shapes for every object and robot link; export a configuration.

The meshes are for looking at (glb/obj export, rerun ``Mesh3D``) and for convex
hulls handed to fcl; collision itself uses the fcl primitives. A scene's cup or bin
is drawn as the convex parts it is collided as (floor and wall segments); a robot
link's ``cup`` shape as an open cylinder of ``CUP_WALL``. Mesh objects of a scene (``shape: mesh``) are read here too
(:func:`load_mesh_object`): their hull or convex decomposition is what is collided.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
import trimesh

from hybrid.errors import InputError, SceneError
from hybrid.world.scene import CUP_WALL, ObjectSpec, Origin, ShapeSpec

if TYPE_CHECKING:  # pragma: no cover
    from hybrid.world.kinematics import World

SECTIONS = 32


MESH_FORMATS = ("obj", "stl", "glb", "gltf", "ply", "off")


def shape_mesh(shape: str, size: tuple[float, ...]) -> trimesh.Trimesh:
    """A mesh in the shape's own frame, centred at its centre (z up)."""
    if shape == "box":
        return trimesh.creation.box(extents=size)
    if shape == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    r, h = size
    if shape == "cylinder":
        return trimesh.creation.cylinder(radius=r, height=h, sections=SECTIONS)
    if shape == "cup":
        wall = min(CUP_WALL, 0.3 * r, 0.3 * h)
        floor = trimesh.creation.cylinder(radius=r, height=wall, sections=SECTIONS)
        floor.apply_translation([0, 0, -h / 2 + wall / 2])
        ring = trimesh.creation.annulus(r_min=r - wall, r_max=r, height=h, sections=SECTIONS)
        return cast(trimesh.Trimesh, trimesh.util.concatenate([ring, floor]))
    raise ValueError(f"unknown shape '{shape}'")


def _colored(mesh: trimesh.Trimesh, color: tuple[float, ...]) -> trimesh.Trimesh:
    rgba = np.clip(np.round(np.array(color) * 255), 0, 255).astype(np.uint8)
    mesh.visual.face_colors = np.tile(rgba, (len(mesh.faces), 1))  # type: ignore[union-attr]
    return mesh


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _parts_mesh(parts: tuple[ShapeSpec, ...]) -> trimesh.Trimesh:
    meshes = []
    for p in parts:
        m = shape_mesh(p.shape, p.size) if p.shape != "convex" else \
            trimesh.Trimesh(np.asarray(p.vertices, float), np.asarray(p.faces, np.int64), process=False)
        m.apply_transform(_pose(p.origin.R, p.origin.t))
        meshes.append(m)
    return cast(trimesh.Trimesh, trimesh.util.concatenate(meshes))


def to_trimesh(obj: ObjectSpec | ShapeSpec, pose: np.ndarray | None = None) -> trimesh.Trimesh:
    """The mesh of a scene object at its scene pose (or at ``pose``, 4x4), colored;
    for a ShapeSpec, at its local origin (times ``pose`` if given). A mesh object is
    drawn as its file's mesh, a bin or cup as its floor and walls."""
    if isinstance(obj, ShapeSpec) and obj.shape == "convex":  # a link's hull, in its bounding box's frame
        base = trimesh.Trimesh(np.asarray(obj.vertices, float), np.asarray(obj.faces, np.int64), process=False)
    elif isinstance(obj, ObjectSpec) and obj.shape == "mesh" and obj.mesh is not None:
        base = trimesh.Trimesh(obj.mesh[0], obj.mesh[1], process=False)
    elif isinstance(obj, ObjectSpec) and obj.shape in ("bin", "cup"):
        base = _parts_mesh(obj.parts())
    else:
        base = shape_mesh(obj.shape, obj.size)
    mesh = _colored(base, obj.color)
    if isinstance(obj, ObjectSpec):
        T = pose if pose is not None else _pose(obj.rotation, obj.position)
    else:
        T = _pose(obj.origin.R, obj.origin.t)
        if pose is not None:
            T = pose @ T
    mesh.apply_transform(T)
    return mesh


def configuration_scene(world: World, q: np.ndarray) -> trimesh.Scene:
    """Every shape of the world at configuration q, one node per shape (named
    ``frame`` or ``frame/k`` for links with several shapes)."""
    fk = world.fk(np.asarray(q, dtype=float), jacobians=False)
    scene = trimesh.Scene()
    for i, f in enumerate(world.frames):
        T = _pose(fk.rot[0, i], fk.pos[0, i])
        for k, sh in enumerate(f.shapes):
            name = f.name if len(f.shapes) == 1 else f"{f.name}/{k}"
            scene.add_geometry(to_trimesh(sh, T), node_name=name, geom_name=name)
    return scene


def export_configuration(world: World, q: np.ndarray, path: str | Path) -> Path:
    """Write the configuration as .glb, .gltf, .obj, .ply or .stl (atomically)."""
    from hybrid.io import atomic_write_bytes, check_writable

    p = check_writable(path, "mesh export")
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in ("glb", "gltf", "obj", "ply", "stl"):
        raise InputError(f"unknown mesh format '.{fmt}'; use .glb, .obj, .ply or .stl", file=p)
    scene = configuration_scene(world, q)
    if fmt in ("ply", "stl"):
        data = scene.to_mesh().export(file_type=fmt)
    else:
        data = scene.export(file_type=fmt)
    atomic_write_bytes(p, data if isinstance(data, bytes) else data.encode("utf-8"))
    return p


def convex_spec(vertices: np.ndarray, color: tuple[float, ...]) -> ShapeSpec:
    """The convex hull of ``vertices`` (object frame) as a ``convex`` shape: origin at the
    centre of its axis-aligned bounding box, vertices relative to it (the ShapeSpec
    convention that KOMO's box culling reads)."""
    hull = trimesh.convex.convex_hull(np.asarray(vertices, float))
    lo, hi = hull.bounds
    c = 0.5 * (lo + hi)
    return ShapeSpec("convex", tuple(float(v) for v in hi - lo), Origin(t=c), color,
                     np.asarray(hull.vertices, float) - c, np.asarray(hull.faces, np.int64))


def load_mesh_object(scene_file: Path, file: str, scale: float, collision: str, color: tuple[float, ...],
                     line: int | None = None, field: str | None = None) -> dict:
    """Read a mesh object's file (relative to the scene file) into ObjectSpec fields:
    ``convex`` (its hull, or the convex decomposition's pieces) and ``mesh`` (what is
    drawn), both centred at the mesh's bounding-box centre (the object's position).

    Why a closed mesh for a decomposition: VHACD voxelizes the inside, which an open
    surface does not have; the hull needs only a volume (points not all in a plane).
    """
    p = Path(file)
    if not p.is_absolute():
        p = Path(scene_file).parent / p

    def fail(msg: str) -> SceneError:
        return SceneError(f"{msg} ({p})", file=scene_file, line=line, field=field)

    fmt = p.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise fail(f"expected a mesh file ({', '.join(MESH_FORMATS)}), got '.{fmt}'")
    if not p.is_file():
        raise fail("mesh file not found")
    try:
        mesh = trimesh.load(str(p), force="mesh", process=True)
    except Exception as exc:  # trimesh raises many kinds on a corrupt file
        raise fail(f"cannot read the mesh file: {type(exc).__name__}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or not np.all(np.isfinite(mesh.vertices)):
        raise fail("expected a triangle mesh, the file has no (finite) faces")
    V = np.asarray(mesh.vertices, float) * scale
    lo, hi = V.min(axis=0), V.max(axis=0)
    if np.any(np.abs(V) > 1e4):
        raise fail("the mesh is more than 10 km across (is it in mm? give scale: 0.001)")
    V = V - 0.5 * (lo + hi)
    F = np.asarray(mesh.faces, np.int64)
    try:
        hull = trimesh.convex.convex_hull(V)
        flat = not hull.volume > 1e-12
    except Exception:  # qhull refuses points in a plane
        flat = True
    if flat:
        raise fail("expected a mesh with a volume, its points lie in a plane (a convex hull needs 3-D)")
    if collision == "decomposition":
        if not mesh.is_watertight:
            raise fail("expected a closed (watertight) mesh for collision: decomposition "
                       "(use collision: hull for an open surface)")
        try:
            from trimesh.decomposition import convex_decomposition

            pieces = convex_decomposition(trimesh.Trimesh(V, F, process=False))
        except ImportError:
            raise fail("collision: decomposition needs the vhacdx package: pip install 'hybrid[mesh]' "
                       "(or use collision: hull)") from None
        convex = tuple(convex_spec(np.asarray(pc["vertices"], float), color) for pc in pieces
                       if len(pc["vertices"]) >= 4)
        if not convex:
            raise fail("the convex decomposition returned no pieces")
    else:
        convex = (convex_spec(V, color),)
    return {"convex": convex, "mesh": (V, F), "file": p}
