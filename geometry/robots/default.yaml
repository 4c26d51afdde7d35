# The default robot of the tower experiments (Toussaint, IJCAI 2015, section 5):
# "a 3DoF arm mounted on a floating base", no articulated fingers.
#
# Floating base = planar (x, y, yaw) on the floor + a prismatic lift (z): the base
# can drive between the side table and the target table, and the lift lets the
# same 3-link arm reach the top of a tower that grows by 0.2 m per post level
# (a fixed shoulder height could not build high towers). The arm is three pitch
# joints (axis y) in the vertical plane the base yaw turns. The gripper frame's
# z axis is the approach direction (it points out of the hand); the planner adds
# a free 6-DoF "manipulation frame" under it for grasps (paper section 4.2).
# Home: elbow up, hand 0.3 m above table height, 0.4 m in front of the base,
# pointing down (the paper's weak homing prior "implies reaching from above").
#
# Format (any chain can be written so): each joint creates a frame named like
# the joint, child of `parent` ("world" or an earlier joint), placed at `origin`
# (xyz + rpy or quaternion w,x,y,z) in the parent frame, then moved by the joint:
# revolute/prismatic along `axis` (in the joint frame), planar = (x, y, yaw) in
# the joint frame's xy plane, free = (translation, rotation vector). `limits` is
# one [lower, upper] per DOF, `home` one value per DOF, `velocity` and
# `acceleration` one drive limit per DOF (m/s, rad/s; m/s^2, rad/s^2; they time the
# path, defaults 0.5 m/s, 1 rad/s, 1 m/s^2, 2 rad/s^2), `shapes` are collision
# and visual shapes (box: full sizes, cylinder: radius, height) in the frame.
name: default
gripper: gripper
# The hand: a pad under the wrist whose face is the gripper frame's origin. A grasp
# holds an object by its top face against the pad (the gripper frame on the top
# face, z pointing into the object); only the pad may touch the held object.
grasp_contact: [gripper]
joints:
  - name: base
    type: planar
    parent: world
    limits: [[-3.0, 3.0], [-3.0, 3.0], [-3.1416, 3.1416]]
    home: [-0.1, 0.0, 0.0]
  - name: lift
    type: prismatic
    parent: base
    axis: [0, 0, 1]
    limits: [[0.3, 3.5]]
    home: [1.2]
    shapes:
      - {shape: box, size: [0.2, 0.2, 0.16], color: [0.25, 0.25, 0.3]}
  - name: shoulder
    type: revolute
    parent: lift
    axis: [0, 1, 0]
    limits: [[-2.6, 2.6]]
    home: [-0.6195]
    shapes:
      - {shape: box, size: [0.5, 0.08, 0.08], origin: {xyz: [0.25, 0, 0]}}
  - name: elbow
    type: revolute
    parent: shoulder
    axis: [0, 1, 0]
    origin: {xyz: [0.5, 0, 0]}
    limits: [[-2.6, 2.6]]
    home: [1.9823]
    shapes:
      - {shape: box, size: [0.45, 0.07, 0.07], origin: {xyz: [0.225, 0, 0]}}
  - name: wrist
    type: revolute
    parent: elbow
    axis: [0, 1, 0]
    origin: {xyz: [0.45, 0, 0]}
    limits: [[-2.6, 2.6]]
    home: [0.208]
    shapes:
      - {shape: box, size: [0.1, 0.12, 0.05], origin: {xyz: [0.05, 0, 0]}}
  - name: gripper
    type: fixed
    parent: wrist
    origin: {xyz: [0.15, 0, 0], rpy: [0, 1.5707963267948966, 0]}
    shapes:
      - {shape: box, size: [0.04, 0.04, 0.05], origin: {xyz: [0, 0, -0.025]}, color: [0.2, 0.2, 0.25]}
