# scene of tower-no-action.pddl (the tower-3 layout)
# layout: hybrid.world.tower.scene_for_pieces(seed=3)
# Conventions: position = shape centre, box size = full (sx, sy, sz),
# cylinder size = (radius, height), yaw about world z. Table tops at z = 0.6.
robot: default
objects:
  side: {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  target: {shape: box, size: [1.0, 1.0, 0.04], position: [0.6, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [-1.0153, -0.9903, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [-1.2597, -0.0511, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  b1: {shape: box, size: [0.3, 0.5, 0.02], position: [-1.5816, 0.7351, 0.61], yaw: -2.6034, color: [0.65, 0.5, 0.3]}
