# scene of cup-6.pddl (hand-written problem)
# made by: hybrid generate scene pddl/cup/domain.pddl pddl/cup/cup-6.pddl --seed 0
# Conventions: position = shape centre, box size = full (sx, sy, sz),
# cylinder and cup size = (radius, height), yaw about world z. Table top at z = 0.6.
robot: default
objects:
  table: {shape: box, size: [1.6, 2.4, 0.04], position: [0.9, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  b1: {shape: box, size: [0.2911, 0.2619, 0.02], position: [1.2537, -0.759, 0.61], yaw: -2.9306, color: [0.65, 0.5, 0.3]}
  b2: {shape: box, size: [0.1123, 0.1099, 0.02], position: [0.9639, -0.4687, 0.61], yaw: 2.2819, color: [0.65, 0.5, 0.3]}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [0.7809, -1.1037, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [0.3214, 0.3993, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  cup: {shape: cup, size: [0.04, 0.1], position: [1.5684, -0.3328, 0.65], yaw: 0.0, color: [0.9, 0.9, 1.0]}
  k1: {shape: box, size: [0.1, 0.1, 0.1], position: [0.8782, 0.9114, 0.65], yaw: -1.1923, color: [0.3, 0.5, 0.8]}
