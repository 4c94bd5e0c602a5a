# MoveIt-style joint limits for the Panda URDF of the example-robot-data package
# (package://example-robot-data/robots/panda_description/urdf/panda.urdf).
# Effort, velocity and position limits come from the URDF's <limit>; this file adds the
# acceleration limits of the Franka FCI documentation (ddq_max), rad/s^2. The finger joints are
# listed as in franka's own joint_limits.yaml; they are locked in the shipped scenario.
joint_limits:
  panda_joint1: {has_acceleration_limits: true, max_acceleration: 15.0}
  panda_joint2: {has_acceleration_limits: true, max_acceleration: 7.5}
  panda_joint3: {has_acceleration_limits: true, max_acceleration: 10.0}
  panda_joint4: {has_acceleration_limits: true, max_acceleration: 12.5}
  panda_joint5: {has_acceleration_limits: true, max_acceleration: 15.0}
  panda_joint6: {has_acceleration_limits: true, max_acceleration: 20.0}
  panda_joint7: {has_acceleration_limits: true, max_acceleration: 20.0}
  panda_finger_joint1: {has_velocity_limits: true, max_velocity: 0.2, has_acceleration_limits: false}
  panda_finger_joint2: {has_velocity_limits: true, max_velocity: 0.2, has_acceleration_limits: false}
