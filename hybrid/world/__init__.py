"""The geometric world: scene files, kinematics with analytic Jacobians, collision.

Light names (scene loading, kinematics) import eagerly; the ones that need fcl or
trimesh load on first use so ``import hybrid.world`` stays cheap.
"""

from __future__ import annotations

from typing import Any

from hybrid.world.scene import (
    JointSpec,
    ObjectSpec,
    Origin,
    RobotSpec,
    Scene,
    ShapeSpec,
    check_against_task,
    load_robot,
    load_scene,
)

_LAZY = {
    "World": "hybrid.world.kinematics",
    "Frame": "hybrid.world.kinematics",
    "FK": "hybrid.world.kinematics",
    "CollisionModel": "hybrid.world.collision",
    "DistanceResult": "hybrid.world.collision",
    "signed_distances": "hybrid.world.collision",
    "distance_jacobian": "hybrid.world.collision",
    "to_trimesh": "hybrid.world.meshes",
    "export_configuration": "hybrid.world.meshes",
    "generate_tower": "hybrid.world.tower",
}

__all__ = [
    "JointSpec", "ObjectSpec", "Origin", "RobotSpec", "Scene", "ShapeSpec",
    "check_against_task", "load_robot", "load_scene",
    "World", "Frame", "FK", "CollisionModel", "DistanceResult", "signed_distances",
    "distance_jacobian", "to_trimesh", "export_configuration", "generate_tower",
]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'hybrid.world' has no attribute '{name}'")
    import importlib

    return getattr(importlib.import_module(mod), name)
