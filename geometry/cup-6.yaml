# scene of cup-6.pddl (hand-written problem)
# made by: hybrid generate scene pddl/cup/domain.pddl pddl/cup/cup-6.pddl --seed 0
# Conventions: position = shape centre, box size = full (sx, sy, sz),
# cylinder and cup size = (radius, height), yaw about world z. Table top at z = 0.6.
robot: default
objects:
  table: {shape: box, size: [1.2, 1.6, 0.04], position: [0.7, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  b1: {shape: box, size: [0.2911, 0.2619, 0.02], position: [0.9618, -0.4995, 0.61], yaw: -2.9306, color: [0.65, 0.5, 0.3]}
  b2: {shape: box, size: [0.1123, 0.1099, 0.02], position: [0.284, 0.3411, 0.61], yaw: -0.6979, color: [0.65, 0.5, 0.3]}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [0.6839, 0.5998, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [1.1948, -0.219, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  cup: {shape: cup, size: [0.04, 0.1], position: [0.3563, -0.6302, 0.65], yaw: 0.0, color: [0.9, 0.9, 1.0]}
  k1: {shape: box, size: [0.1, 0.1, 0.1], position: [0.1893, -0.147, 0.65], yaw: -1.6924, color: [0.3, 0.5, 0.8]}
