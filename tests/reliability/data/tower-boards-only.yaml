# scene of tower-boards-only.pddl
robot: default
objects:
  side:   {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true}
  target: {shape: box, size: [1.0, 1.0, 0.04], position: [0.6, 0.0, 0.58], fixed: true}
  b1: {shape: box, size: [0.3, 0.5, 0.02], position: [-1.5, 0.6, 0.61]}
  b2: {shape: box, size: [0.3, 0.5, 0.02], position: [-1.0, 0.6, 0.61]}
  b3: {shape: box, size: [0.3, 0.5, 0.02], position: [-1.0, -0.4, 0.61]}
