# blocks-4.pddl for a Panda fixed at the back edge of a small table (robots extra).
# The Panda reaches ~0.85 m from its shoulder, less from above: the table
# (0.44 x 0.6 m, top at z = 0.6) lies within its reach everywhere, its root link
# 0.1 m behind the table's edge (a pedestal, not modelled). Blocks are 5 cm cubes
# (the fingers open 8 cm). Conventions as in geometry/README.md.
robot: {urdf: panda, base: {fixed: [-0.12, 0.0, 0.6, 0.0]}}
objects:
  table: {shape: box, size: [0.44, 0.6, 0.04], position: [0.22, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  b1: {shape: box, size: [0.05, 0.05, 0.05], position: [0.3, -0.15, 0.625], yaw: 0.3, color: [0.3, 0.5, 0.8]}
  b2: {shape: box, size: [0.05, 0.05, 0.05], position: [0.3, -0.15, 0.675], yaw: 0.3, color: [0.8, 0.3, 0.3]}
  b3: {shape: box, size: [0.05, 0.05, 0.05], position: [0.3, -0.15, 0.725], yaw: 0.3, color: [0.3, 0.7, 0.3]}
  b4: {shape: box, size: [0.05, 0.05, 0.05], position: [0.3, -0.15, 0.775], yaw: 0.3, color: [0.9, 0.8, 0.2]}
