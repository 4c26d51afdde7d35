# pddl/shelf/shelf-obstacle.pddl: a table in front of the default robot with a low shelf
# board over its far half (an obstacle: fixed, not a PDDL object). k1 stands under the
# board with 4 cm above its top, so it cannot be grasped from above: level 2 tries the
# side grasps first (hybrid.motion.grasps: something overhangs it), the hand comes in
# horizontally from the robot's side and slides k1 out before lifting it. k2 stands in
# the open and is grasped from the top. Both go onto the tray on the robot's right.
robot: default
objects:
  table: {shape: box, size: [0.6, 0.8, 0.04], position: [0.7, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  board: {shape: box, size: [0.3, 0.5, 0.02], position: [0.85, 0.1, 0.75], fixed: true, color: [0.4, 0.4, 0.45]}
  tray: {shape: box, size: [0.4, 0.4, 0.04], position: [0.2, -0.75, 0.58], fixed: true, color: [0.45, 0.5, 0.4]}
  k1: {shape: box, size: [0.06, 0.06, 0.1], position: [0.8, 0.05, 0.65], color: [0.9, 0.2, 0.2]}
  k2: {shape: box, size: [0.06, 0.06, 0.1], position: [0.55, -0.25, 0.65], color: [0.2, 0.3, 0.9]}
