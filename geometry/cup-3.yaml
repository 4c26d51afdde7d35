# scene of cup-3.pddl (hand-written problem)
# made by: hybrid generate scene pddl/cup/domain.pddl pddl/cup/cup-3.pddl --seed 0
# Conventions: position = shape centre, box size = full (sx, sy, sz),
# cylinder and cup size = (radius, height), yaw about world z. Table top at z = 0.6.
robot: default
objects:
  table: {shape: box, size: [1.2, 1.6, 0.04], position: [0.7, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  b1: {shape: box, size: [0.2911, 0.2619, 0.02], position: [0.3302, 0.5593, 0.61], yaw: 1.443, color: [0.65, 0.5, 0.3]}
  cup: {shape: cup, size: [0.04, 0.1], position: [0.5734, -0.562, 0.65], yaw: 0.0, color: [0.9, 0.9, 1.0]}
  k1: {shape: box, size: [0.1, 0.1, 0.1], position: [0.2717, 0.2628, 0.65], yaw: -2.9637, color: [0.3, 0.5, 0.8]}
