# Two posts and two boards on the side table; tests move them to final poses.
robot: default
objects:
  side:   {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true}
  target: {shape: box, size: [1.0, 1.0, 0.04], position: [0.6, 0.0, 0.58], fixed: true}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [-0.6, -0.5, 0.7]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [-0.6, 0.5, 0.7]}
  b1: {shape: box, size: [0.5, 0.12, 0.02], position: [-1.2, 0.0, 0.61]}
  k1: {shape: box, size: [0.08, 0.08, 0.08], position: [-1.6, 0.8, 0.64]}
