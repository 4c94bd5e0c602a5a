# Vendor URDF scenario: the UR5 URDF of the example-robot-data package as it is (package://
# meshes, .dae visuals), its <limit> values, MoveIt-style acceleration limits; an unknown 5 kg
# payload, joint friction and rotor inertia missing from the model; the default scenario's path.
# ROS 2 params file: `ilc-experiment --scenario ur5_urdf` and every node (`--ros-args
# --params-file`).
/**:
  ros__parameters:
    scenario:
      name: ur5_urdf
    robot:
      description: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
      limits: package://robot_path/models/example_robot_data/ur5_joint_limits.yaml  # MoveIt format
      joints: ""                    # '' = every movable joint
    path:
      # rad, 6 values per waypoint (shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3)
      waypoints: [-1.20, -2.20,  2.00, -1.50, -1.57,  0.00,
                  -0.60, -0.40,  0.20, -1.00, -1.20,  0.40,
                   0.00, -2.20,  2.00, -1.40, -1.40,  0.80,
                   0.60, -0.40,  0.20, -1.00, -1.20,  1.20,
                   1.20, -2.20,  2.00, -1.50, -1.57,  1.60]
    plant:                          # the true plant: what the nominal model does not know
      payload_body: tool0           # the flange (default: the last link, wrist_3_link)
      payload_mass: 5.0             # kg (the UR5e's rated payload), on body tool0
      payload_com: [0.0, 0.0, 0.06] # m, in the tool0 frame
      payload_inertia: [0.006, 0.006, 0.004]
      damping: [2.0, 2.0, 1.5, 0.4, 0.4, 0.4]            # N m s/rad
      frictionloss: [4.0, 4.0, 3.0, 0.8, 0.8, 0.8]       # N m
      armature: [0.3, 0.3, 0.2, 0.04, 0.04, 0.04]        # kg m^2
      mass_scale: 1.0
    controller:
      rate_hz: 1000.0
      kp: [1000.0, 1000.0, 700.0, 150.0, 150.0, 100.0]   # N m/rad
      kd: [60.0, 60.0, 40.0, 6.0, 6.0, 4.0]              # N m s/rad
    sim:
      noise_q_std: 1.0e-5           # rad (encoder-level)
      noise_qd_std: 1.0e-3          # rad/s
      noise_tau_std: 0.1            # N m
      seed: 1
      settle_time: 0.2
      # what the joint_states report (a real joint_state_broadcaster), see docs/robots.md
      joint_states_rate_hz: 500.0   # Hz, below the 1 kHz controller
      stamp_jitter_std: 2.0e-5      # s
      drop_rate: 0.01               # 1 % of the joint_states lost
      torque_delay: 0.002           # s, measured effort lags the applied torque
      torque_scale_error: [0.003, -0.003, 0.003, -0.003, 0.003, -0.003]  # calibrated
      torque_bias: [0.2, 0.2, 0.2, 0.05, 0.05, 0.05]    # N m
      encoder_resolution: 2.0e-5    # rad
    planner:
      grid_intervals: 1000
      effort_scale: 0.95            # 5 % torque headroom for the PD feedback
    learner:
      mode: hybrid                  # identified payload/friction/armature + alpha (or: alpha)
      payload_body: tool0           # the body the hybrid mode identifies a payload on
      gamma1: 0.0
      gamma2: 0.5                   # damps the run-to-run oscillation of the time law
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
      max_gap: 0.01                 # s: bridge lost joint_states up to 10 ms
      period_tolerance: 0.25        # stamps within 1/4 period of the 2 ms grid: jitter, snapped
      torque_delay: 0.002           # s, known from the drive's datasheet: compensated
    experiment:
      iterations: 6
