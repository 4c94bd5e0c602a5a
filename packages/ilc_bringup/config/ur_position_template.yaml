# Template for a position-controlled UR-class arm driven through ros2_control: the
# joint_trajectory_controller (JTC) claims the position command interface, so references carry
# no effort field (planner.feedforward none), the drive's own position servo follows them, and
# the joint_state_broadcaster publishes the joints in alphabetical order at 500 Hz with the
# effort as motor current in A (robot.effort_scale turns it into N m).
#
#   ilc-experiment --robot external --scenario ur_position_template     # against the real arm
#   ros2 launch ilc_bringup ilc_robot.launch.py params_file:=<this file>
#
# Copy it and set robot.*, path.*, robot.effort_scale and the limits for your arm
# (docs/deployment.md). plant.* and sim.* only matter when the simulator stands in for the
# arm's driver (robot_sim_node --ros-args --params-file <this file>, tests/test_external_robot.py):
# they make it publish and behave as the UR driver does.
/**:
  ros__parameters:
    scenario:
      name: ur_position_template
    robot:
      description: ur5e             # shipped model (or a path to your arm's URDF)
      limits: ""                    # '' = the model's limits.yaml (datasheet)
      # N m per published effort unit, per joint: the UR driver publishes motor currents, A.
      # Torque constant x gear ratio of each joint size (size 3, 3, 3, 1, 1, 1); calibrate yours.
      effort_scale: [10.7, 10.7, 10.7, 7.0, 7.0, 7.0]
    path:
      # rad, 6 values per waypoint (shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3)
      waypoints: [-1.20, -2.20,  2.00, -1.50, -1.57,  0.00,
                  -0.60, -0.40,  0.20, -1.00, -1.20,  0.40,
                   0.00, -2.20,  2.00, -1.40, -1.40,  0.80,
                   0.60, -0.40,  0.20, -1.00, -1.20,  1.20,
                   1.20, -2.20,  2.00, -1.50, -1.57,  1.60]
    controller:
      rate_hz: 500.0                # the UR controller's 2 ms cycle
      command_interface: position   # the JTC claims position: no effort field is sent
      gravity_compensation: false
      kp: [1000.0, 1000.0, 700.0, 150.0, 150.0, 100.0]   # N m/rad (the simulated drive servo)
      kd: [60.0, 60.0, 40.0, 6.0, 6.0, 4.0]              # N m s/rad
    planner:
      grid_intervals: 1000
      effort_scale: 0.85            # 15 % torque headroom: the drive's own servo corrects
                                    # what its model lacks (the payload) by feedback
      feedforward: none             # position interface: the JTC rejects an effort field
      approach_scale: 0.8           # approach moves within 80 % of the limits
      reference_rate_hz: 100.0      # points per second; the JTC interpolates between them
      start_delay: 1.5              # s between the start check's sample and the motion
    learner:
      mode: hybrid
      payload_body: tool0
      gamma1: 0.0
      gamma2: 0.5
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
      max_gap: 0.01                 # s: bridge lost joint_states up to 10 ms
      period_tolerance: 0.25
      max_tracking_error: 0.1       # rad: a run lagging more did not run as planned: refused
    experiment:
      iterations: 6
      safe_start: true              # a hold, then slow runs at a fraction of the limits
      safe_start_effort: [0.5, 0.85]
      safe_start_velocity: [0.2, 0.85]
      safe_start_hold: 2.0
      safe_start_hold_effort: [0.9, 0.85]
      start_tolerance: 0.01         # rad: a run starts only this close to the path start
    # -- the simulator as the UR driver (ignored by the learner and the planner) ----------------
    plant:                          # what the arm has and the model lacks: a 5 kg payload,
      payload_body: tool0           # friction and rotor inertia
      payload_mass: 5.0
      payload_com: [0.0, 0.0, 0.06]
      payload_inertia: [0.006, 0.006, 0.004]
      damping: [2.0, 2.0, 1.5, 0.4, 0.4, 0.4]
      frictionloss: [4.0, 4.0, 3.0, 0.8, 0.8, 0.8]
      armature: [0.3, 0.3, 0.2, 0.04, 0.04, 0.04]
    sim:
      position_servo_bandwidth_hz: 10.0
      realtime_factor: 1.0          # a driver runs in real time
      idle_rate_hz: 500.0           # and publishes at its rate between motions too
      teleport_to_start: false      # nothing moves the arm back but the approach move
      joint_states_order: alphabetical  # as a joint_state_broadcaster with a URDF publishes
      extra_joints: ""
      joint_states_rate_hz: 500.0
      noise_q_std: 1.0e-5
      noise_qd_std: 1.0e-3
      noise_tau_std: 0.1
      seed: 1
      settle_time: 0.2
      drop_rate: 0.0
      encoder_resolution: 2.0e-5
