"""trimesh shapes for every object and robot link; export a configuration.

The meshes are for looking at (glb/obj export, rerun ``Mesh3D``) and for convex
hulls handed to fcl; collision itself uses the fcl primitives. A cup is an open
container here (floor + wall of ``CUP_WALL`` thickness), the closed cylinder in
collision.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from hybrid.errors import InputError
from hybrid.world.scene import ObjectSpec, ShapeSpec

if TYPE_CHECKING:  # pragma: no cover
    from hybrid.world.kinematics import World

CUP_WALL = 0.008
SECTIONS = 32


def shape_mesh(shape: str, size: tuple[float, ...]) -> trimesh.Trimesh:
    """A mesh in the shape's own frame, centred at its centre (z up)."""
    if shape == "box":
        return trimesh.creation.box(extents=size)
    r, h = size
    if shape == "cylinder":
        return trimesh.creation.cylinder(radius=r, height=h, sections=SECTIONS)
    if shape == "cup":
        wall = min(CUP_WALL, 0.3 * r, 0.3 * h)
        floor = trimesh.creation.cylinder(radius=r, height=wall, sections=SECTIONS)
        floor.apply_translation([0, 0, -h / 2 + wall / 2])
        ring = trimesh.creation.annulus(r_min=r - wall, r_max=r, height=h, sections=SECTIONS)
        return trimesh.util.concatenate([ring, floor])
    raise ValueError(f"unknown shape '{shape}'")


def _colored(mesh: trimesh.Trimesh, color: tuple[float, ...]) -> trimesh.Trimesh:
    rgba = np.clip(np.round(np.array(color) * 255), 0, 255).astype(np.uint8)
    mesh.visual.face_colors = np.tile(rgba, (len(mesh.faces), 1))
    return mesh


def _pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def to_trimesh(obj: ObjectSpec | ShapeSpec, pose: np.ndarray | None = None) -> trimesh.Trimesh:
    """The mesh of a scene object at its scene pose (or at ``pose``, 4x4), colored;
    for a ShapeSpec, at its local origin (times ``pose`` if given)."""
    if getattr(obj, "shape", None) == "convex":  # a link's hull, in its bounding box's frame
        base = trimesh.Trimesh(np.asarray(obj.vertices, float), np.asarray(obj.faces, np.int64), process=False)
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
