# pddl/shelf/shelf-obstacle.pddl for a Panda fixed at the back edge of a table (robots
# extra): the side-grasp demo. A low shelf board (an obstacle: fixed, not a PDDL
# object) covers the table's far half; k1 stands under it with 4 cm above its top, so
# no hand gets in from above: level 2 tries the side grasps first (something overhangs
# it), the hand comes in horizontally from the robot's side, the fingers close across
# k1's faces (its y axis), and level 3 slides k1 out before lifting it. k2 stands in the
# open and is grasped from the top. Both go onto the tray on the robot's right.
# Why 14 cm tall boxes: a horizontal Panda hand holds an object at its wrist's height,
# and the wrist (link 7) reaches 4.4 cm below the approach axis, plus the 2 cm
# collision margin: a 5 cm cube on a table cannot be side-grasped by a Panda at all.
robot: {urdf: panda, base: {fixed: [-0.12, 0.0, 0.6, 0.0]}}
objects:
  table: {shape: box, size: [0.7, 0.7, 0.04], position: [0.35, 0.1, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  board: {shape: box, size: [0.3, 0.5, 0.02], position: [0.6, 0.1, 0.79], fixed: true, color: [0.4, 0.4, 0.45]}
  tray: {shape: box, size: [0.3, 0.25, 0.04], position: [0.25, -0.4, 0.58], fixed: true, color: [0.45, 0.5, 0.4]}
  k1: {shape: box, size: [0.05, 0.05, 0.14], position: [0.55, 0.05, 0.67], color: [0.9, 0.2, 0.2]}
  k2: {shape: box, size: [0.05, 0.05, 0.14], position: [0.3, 0.33, 0.67], color: [0.2, 0.3, 0.9]}
