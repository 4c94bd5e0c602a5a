# The default scenario (ur5e_payload) with the paper's method as written: alpha alone
# (learner.mode: alpha) and eq. 7 with plain 2-norms, solved as an SOCP (learner.objective: paper;
# docs/objective.md). Everything but the name and the learner settings is the default scenario's
# (checked by a test). The weights differ from the squared form's because the terms are norms,
# which switch a correction off rather than shrink it.
# ROS 2 params file: `ilc-experiment --scenario ur5e_payload_paper`, or the nodes'
# `--ros-args --params-file`.
/**:
  ros__parameters:
    scenario:
      name: ur5e_payload_paper
    robot:
      description: ur5e             # shipped model (or a path to an MJCF/URDF)
      limits: ""                    # '' = the model's limits.yaml (datasheet)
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
      # beyond the hybrid learner's parametric model (alpha learns these):
      link_mass_scale: [1.0, 1.04, 1.06, 1.0, 1.0, 1.0]  # upper arm +4 %, forearm +6 %
      stribeck_static: [5.0, 5.0, 3.8, 1.0, 1.0, 1.0]    # N m, static friction (>= frictionloss)
      stribeck_velocity: [0.05]                          # rad/s
      ripple_amplitude: [1.5, 1.5, 1.0, 0.2, 0.2, 0.2]   # N m, position-dependent torque ripple
      ripple_period: [0.7]                               # rad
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
      torque_scale_error: [0.003, -0.003, 0.003, -0.003, 0.003, -0.003]  # a calibrated sensor
      torque_bias: [0.2, 0.2, 0.2, 0.05, 0.05, 0.05]    # N m
      encoder_resolution: 2.0e-5    # rad
    planner:
      grid_intervals: 1000
      effort_scale: 0.95            # 5 % torque headroom for the PD feedback
      start_delay: 1.5              # s: time for the 3000-point reference to reach the simulator
                                    # (0.5 s was too short with the machine loaded)
    learner:
      mode: alpha                   # the paper's method: alpha alone
      payload_body: tool0           # the body the hybrid mode identifies a payload on
      objective: paper              # eq. 7 with plain norms, an SOCP
      gamma1: 0.0
      gamma2: 0.7                   # norms: switch the change off rather than shrink it
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
      max_gap: 0.01                 # s: bridge lost joint_states up to 10 ms
      period_tolerance: 0.25        # stamps within 1/4 period of the 2 ms grid: jitter, snapped
      torque_delay: 0.002           # s, known from the drive's datasheet: compensated
    experiment:
      iterations: 6
      start_tolerance: 0.05         # rad: the PD holds the path start up to 0.04 rad off under
                                    # the 5 kg the nominal model lacks (alpha mode)
      safe_start: false             # true: a hold, then slow runs at a fraction of the limits
      safe_start_effort: [0.5, 0.85]     # fraction of the torque limits, moving runs 0, 1 (alpha)
      safe_start_velocity: [0.2, 0.85]   # velocity/acceleration-limit fraction, moving runs 0, 1
      safe_start_hold: 2.0               # s, hybrid: iteration 0 holds the path start
      safe_start_hold_effort: [0.9, 0.85] # torque-limit fraction after the hold, moving runs 0, 1
