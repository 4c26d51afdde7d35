# tower-6-s0 (pddl/tower/tower-6-s0.pddl) for a Panda on the default robot's planar base
# and lift (robots extra). The objects are those of geometry/tower-6-s0.yaml. The posts
# (10 cm across) and boards are wider than the Panda's fingers open (8 cm), so this
# scene keeps the paper's abstract grasp: the gripper frame 12 mm above the top face
# (grasp_depth -0.012: the finger pads just clear of it), the hand and fingers the only
# links that may touch the held object, and no `grasp_width` (the fingers' opening and
# roll are not modelled: hybrid.motion.grasps treats the hand as a pad). Home: the arm
# reaching forward and down (the gripper 0.5 m in front of and 5 cm below its root
# link, pointing down), so the lift carries the root link above the objects it reaches
# for (the ready pose has the gripper 0.49 m above it, which put the root link through
# the table).
robot:
  urdf: panda
  base: {planar-lift: [-0.1, 0.0, 0.0, 0.9]}
  grasp_depth: -0.012
  grasp_width: null  # the abstract grasp: no finger opening to fit, no finger roll (hybrid.motion.grasps)
  home: {panda_joint1: 0.0, panda_joint2: 0.689, panda_joint3: 0.0, panda_joint4: -2.279,
         panda_joint5: 0.0, panda_joint6: 2.968, panda_joint7: 0.785}
objects:
  side: {shape: box, size: [1.7, 2.5, 0.04], position: [-1.15, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  target: {shape: box, size: [1.0, 1.0, 0.04], position: [0.6, 0.0, 0.58], fixed: true, color: [0.55, 0.45, 0.35]}
  c1: {shape: cylinder, size: [0.05, 0.2], position: [-0.4382, -0.347, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  c2: {shape: cylinder, size: [0.05, 0.2], position: [-1.5975, 0.3006, 0.7], yaw: 0.0, color: [0.85, 0.55, 0.2]}
  b1: {shape: box, size: [0.1809, 0.1246, 0.02], position: [-1.1732, 0.9504, 0.61], yaw: -1.1923, color: [0.65, 0.5, 0.3]}
  b2: {shape: box, size: [0.3738, 0.464, 0.02], position: [-0.9608, -0.2838, 0.61], yaw: 0.9248, color: [0.65, 0.5, 0.3]}
  b3: {shape: box, size: [0.2631, 0.661, 0.02], position: [-1.4785, -0.1886, 0.61], yaw: 0.2605, color: [0.65, 0.5, 0.3]}
  b4: {shape: box, size: [0.1008, 0.6144, 0.02], position: [-0.7868, 0.0619, 0.61], yaw: -2.2928, color: [0.65, 0.5, 0.3]}
