# tower-3 (pddl/tower/tower-3.pddl) with the target table 6 m away: out of the robot's reach.
robot: default
objects:
  side:   {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true}
  target: {shape: box, size: [1.0, 1.0, 0.04], position: [6.0, 0.0, 0.58], fixed: true}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [-1.0153, -0.9903, 0.7]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [-1.2597, -0.0511, 0.7]}
  b1: {shape: box, size: [0.3, 0.5, 0.02], position: [-1.5816, 0.7351, 0.61], yaw: -2.6034}
