# Vendor URDF scenario: the Panda URDF of the example-robot-data package as it is (package://
# meshes, hand and fingers); the 7 arm joints are controlled, the two finger joints are locked
# (open 4 cm each) in the model and in the plant alike. Limits: the URDF's <limit> plus
# MoveIt-style acceleration limits. The true plant carries an unknown 2 kg object at the hand's
# TCP, joint friction and rotor inertia that the model lacks.
# ROS 2 params file: `ilc-experiment --scenario panda_urdf` and every node (`--ros-args
# --params-file`).
/**:
  ros__parameters:
    scenario:
      name: panda_urdf
    robot:
      description: package://example-robot-data/robots/panda_description/urdf/panda.urdf
      limits: package://robot_path/models/example_robot_data/panda_joint_limits.yaml
      joints: "panda_joint1 panda_joint2 panda_joint3 panda_joint4 panda_joint5 panda_joint6 panda_joint7"
      locked_positions: [0.04]      # m, both fingers
    path:
      # rad, 7 values per waypoint
      waypoints: [ 2.02, -1.25, -0.82, -0.89, -2.05,  0.07, -2.01,
                   1.63, -0.50, -0.80, -0.68, -0.80,  1.63, -0.58,
                  -0.89, -0.34, -1.47, -2.69,  1.64,  1.92, -0.17,
                   0.83,  1.09, -0.48, -0.91,  1.13,  0.16, -1.60,
                   1.11,  0.62, -1.39, -0.59,  1.33,  0.73, -0.71]
    plant:
      payload_mass: 2.0             # kg, at the hand's TCP
      payload_body: panda_hand_tcp
      payload_com: [0.0, 0.0, 0.0]
      payload_inertia: [0.005, 0.005, 0.005]
      damping: [1.0, 1.0, 1.0, 1.0, 0.3, 0.3, 0.3]        # N m s/rad, on top of the URDF's 0.003
      frictionloss: [2.0, 2.0, 2.0, 2.0, 0.5, 0.5, 0.5]   # N m
      armature: [0.2, 0.2, 0.2, 0.2, 0.05, 0.05, 0.05]    # kg m^2
      mass_scale: 1.0
    controller:
      rate_hz: 1000.0
      kp: [600.0, 600.0, 600.0, 600.0, 100.0, 100.0, 60.0]   # N m/rad
      kd: [40.0, 40.0, 40.0, 40.0, 6.0, 6.0, 4.0]            # N m s/rad
    sim:
      noise_q_std: 1.0e-5
      noise_qd_std: 1.0e-3
      noise_tau_std: 0.05
      seed: 3
      settle_time: 0.2
      # what the joint_states report (a real joint_state_broadcaster), see docs/robots.md
      joint_states_rate_hz: 500.0   # Hz, below the 1 kHz controller
      stamp_jitter_std: 2.0e-5      # s
      drop_rate: 0.01               # 1 % of the joint_states lost
      torque_delay: 0.002           # s, measured effort lags the applied torque
      torque_scale_error: [0.003, -0.003, 0.003, -0.003, 0.003, -0.003, 0.003]  # calibrated
      torque_bias: [0.2, 0.2, 0.2, 0.05, 0.05, 0.05, 0.05]    # N m
      encoder_resolution: 2.0e-5    # rad
    planner:
      grid_intervals: 1000
      effort_scale: 0.95
    learner:
      mode: hybrid                  # identified payload/friction/armature + alpha (or: alpha)
      payload_body: panda_hand_tcp       # the body the hybrid mode identifies a payload on
      gamma1: 0.0
      gamma2: 0.5
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
      max_gap: 0.01                 # s: bridge lost joint_states up to 10 ms
      period_tolerance: 0.25        # stamps within 1/4 period of the 2 ms grid: jitter, snapped
      torque_delay: 0.002           # s, known from the drive's datasheet: compensated
    experiment:
      iterations: 6
