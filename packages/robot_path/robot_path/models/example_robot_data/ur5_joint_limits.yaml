# MoveIt-style joint limits for the UR5 URDF of the example-robot-data package
# (package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf).
# Effort, velocity and position limits come from the URDF's <limit>; this file adds what a URDF
# cannot hold: acceleration limits (UR publishes none; 40 rad/s^2 as for the shipped ur5e model,
# high enough that the torque limits bind). Units: rad/s, rad/s^2, N m, rad.
joint_limits:
  shoulder_pan_joint: {has_acceleration_limits: true, max_acceleration: 40.0}
  shoulder_lift_joint: {has_acceleration_limits: true, max_acceleration: 40.0}
  elbow_joint: {has_acceleration_limits: true, max_acceleration: 40.0}
  wrist_1_joint: {has_acceleration_limits: true, max_acceleration: 40.0}
  wrist_2_joint: {has_acceleration_limits: true, max_acceleration: 40.0}
  wrist_3_joint: {has_acceleration_limits: true, max_acceleration: 40.0}
