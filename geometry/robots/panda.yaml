# Franka Emika Panda from example-robot-data (the robots extra: pip install -e ".[robots]").
# A robot entry: a URDF plus what the URDF does not say (see hybrid/world/urdf.py).
# Scenes name it (`robot: panda`) or override fields (`robot: {urdf: panda, base: planar-lift}`).
#
# Mount: by default its root link (panda_link0) at the world origin; a scene sets
# `base: {fixed: [x, y, z, yaw]}` (on a table) or `base: planar-lift` (the default
# robot's planar base and lift; `base: {planar-lift: [x, y, yaw, height]}` sets its home).
# Gripper: panda_hand_tcp, the URDF's frame between the finger pads (0.1034 m from
# the hand), z along the approach. A top grasp puts it `grasp_depth` below the
# object's top face, so the pads (1.85 cm tall) hold the sides; the fingers are
# locked open at 4 cm each: `grasp_width` 0.08, the gap between them, along the
# gripper frame's y (the fingers' closing axis). An object wider than that across
# the fingers gets no such grasp, and the fingers close along a box's face normal.
# Home: the Panda's "ready" pose (the SRDF's default state), hand pointing down.
# Velocities from the URDF; accelerations: Franka's datasheet limits (rad/s^2).
# Self-collision: adjacent links and the SRDF's disabled pairs are not checked.
name: panda
urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
gripper: panda_hand_tcp
grasp_contact: [panda_hand, panda_leftfinger, panda_rightfinger]
grasp_depth: 0.015
grasp_width: 0.08
locked: {panda_finger_joint1: 0.04}
home: {panda_joint1: 0.0, panda_joint2: -0.7854, panda_joint3: 0.0, panda_joint4: -2.3562,
       panda_joint5: 0.0, panda_joint6: 1.5708, panda_joint7: 0.7854}
acceleration: {panda_joint1: 15.0, panda_joint2: 7.5, panda_joint3: 10.0, panda_joint4: 12.5,
               panda_joint5: 15.0, panda_joint6: 20.0, panda_joint7: 20.0}
