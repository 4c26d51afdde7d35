# scene of cup-3.pddl (hand-written problem)
# made by: hybrid generate scene pddl/cup/domain.pddl pddl/cup/cup-3.pddl --seed 0
# Conventions: position = shape centre, box size = full (sx, sy, sz),
# cylinder and cup size = (radius, height), yaw about world z. Table top at z = 0.6.
robot: default
objects:
  table: {shape: box, size: [1.6, 2.4, 0.04], position: [0.9, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  b1: {shape: box, size: [0.2911, 0.2619, 0.02], position: [1.0642, 0.537, 0.61], yaw: 2.5934, color: [0.65, 0.5, 0.3]}
  cup: {shape: cup, size: [0.04, 0.1], position: [0.1817, 0.5374, 0.65], yaw: 0.0, color: [0.9, 0.9, 1.0]}
  k1: {shape: box, size: [0.1, 0.1, 0.1], position: [1.57, 0.7391, 0.65], yaw: 0.2741, color: [0.3, 0.5, 0.8]}
