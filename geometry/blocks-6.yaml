# scene of blocks-6.pddl (hand-written problem)
# made by: hybrid generate scene pddl/blocksworld/domain.pddl pddl/blocksworld/blocks-6.pddl --seed 0
# Conventions: position = shape centre, box size = full (sx, sy, sz),
# cylinder and cup size = (radius, height), yaw about world z. Table top at z = 0.6.
robot: default
objects:
  table: {shape: box, size: [1.6, 2.4, 0.04], position: [0.9, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  b1: {shape: box, size: [0.1, 0.1, 0.1], position: [0.5455, -1.0741, 0.65], yaw: 0.8606, color: [0.3, 0.5, 0.8]}
  b2: {shape: box, size: [0.1, 0.1, 0.1], position: [0.5455, -1.0741, 0.75], yaw: 0.8606, color: [0.3, 0.5, 0.8]}
  b3: {shape: box, size: [0.1, 0.1, 0.1], position: [0.5455, -1.0741, 0.85], yaw: 0.8606, color: [0.3, 0.5, 0.8]}
  b4: {shape: box, size: [0.1, 0.1, 0.1], position: [1.3824, 0.9658, 0.65], yaw: -3.0377, color: [0.3, 0.5, 0.8]}
  b5: {shape: box, size: [0.1, 0.1, 0.1], position: [1.3824, 0.9658, 0.75], yaw: -3.0377, color: [0.3, 0.5, 0.8]}
  b6: {shape: box, size: [0.1, 0.1, 0.1], position: [1.3824, 0.9658, 0.85], yaw: -3.0377, color: [0.3, 0.5, 0.8]}
