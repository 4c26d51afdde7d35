# a box, a ball and a mesh block (tests/data/meshes/block.stl) into open bins
robot: default
objects:
  worktable: {shape: box, size: [0.8, 1.2, 0.04], position: [0.7, 0.0, 0.58], fixed: true}
  redbin:    {shape: bin, size: [0.25, 0.25, 0.06], wall: 0.01, position: [0.2, 0.45, 0.63], fixed: true, color: [0.9, 0.3, 0.3]}
  greenbin:  {shape: bin, size: [0.25, 0.25, 0.06], wall: 0.01, position: [0.6, 0.45, 0.63], fixed: true, color: [0.3, 0.9, 0.3]}
  b1:   {shape: box, size: [0.08, 0.08, 0.08], position: [0.5, -0.4, 0.64], color: [0.9, 0.1, 0.1]}
  ball: {shape: sphere, size: [0.03], position: [0.7, -0.4, 0.63], color: [0.1, 0.8, 0.1]}
  m1:   {shape: mesh, file: ../meshes/block.stl, position: [0.9, -0.4, 0.625], color: [0.1, 0.6, 0.3]}
