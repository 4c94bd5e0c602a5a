# Test scenario: 2-DOF vertical planar arm with an unknown 1 kg tip payload and joint friction.
# ROS 2 params file: used by `ilc-experiment --scenario planar2_payload` and by every node
# (`--ros-args --params-file`).
/**:
  ros__parameters:
    scenario:
      name: planar2_payload
    robot:
      description: planar2          # shipped model (or a path to an MJCF/URDF)
      limits: ""                    # '' = the model's limits.yaml
    path:
      # rad, 2 values per waypoint
      waypoints: [-1.2, 0.3,  -0.4, -0.6,  0.5, 0.4,  1.2, -0.2]
    plant:                          # what the nominal model does not know
      payload_body: tool0           # the flange (default: the last link, link2)
      payload_mass: 1.0
      payload_com: [0.0, 0.0, 0.0]
      payload_inertia: [0.0005, 0.0005, 0.0005]
      damping: [0.4, 0.2]
      frictionloss: [0.5, 0.3]
      armature: [0.02, 0.01]
      mass_scale: 1.0
      link_mass_scale: [1.05, 1.0]  # beyond the hybrid learner's parametric model
      stribeck_static: [0.7, 0.4]   # N m (>= frictionloss)
      stribeck_velocity: [0.05]     # rad/s
      ripple_amplitude: [0.3, 0.15] # N m
      ripple_period: [0.5]          # rad
    controller:
      rate_hz: 1000.0
      kp: [600.0, 300.0]
      kd: [30.0, 15.0]
    sim:
      noise_q_std: 1.0e-5
      noise_qd_std: 1.0e-3
      noise_tau_std: 0.02
      seed: 7
      settle_time: 0.2
    planner:
      grid_intervals: 500
      effort_scale: 0.95            # 5 % torque headroom for the PD feedback
    learner:
      mode: hybrid                  # identified payload/friction/armature + alpha (or: alpha)
      payload_body: tool0           # the body the hybrid mode identifies a payload on
      gamma1: 0.0
      gamma2: 0.0
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
    experiment:
      iterations: 5
      safe_start: false
      safe_start_effort: [0.8, 0.9]      # fraction of the torque limits, moving runs 0, 1 (alpha)
      safe_start_velocity: [0.25, 0.85]  # velocity/acceleration-limit fraction, moving runs 0, 1
      safe_start_hold: 2.0               # s, hybrid: iteration 0 holds the path start
      safe_start_hold_effort: [0.9, 0.85] # torque-limit fraction after the hold, moving runs 0, 1
