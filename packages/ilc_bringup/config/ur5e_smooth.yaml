# Smooth variant of the UR5e scenario: the arm, 5 kg payload, friction, armature, path and gains of
# the default scenario (ur5e_payload), with the feed-forward torque rate of every joint bounded by
# planner.torque_rate_limit (see docs/torque_rate.md). Plans are smooth instead of bang-bang.
# It is the default scenario as it was before that one gained its learner.mode hybrid, the
# mismatch beyond the parametric model (link masses, Stribeck friction, torque ripple) and the
# joint_states sensor model (500 Hz, jitter, drops, torque delay): here the learner is the paper's
# alpha alone, the joint_states are every controller sample, and planner.start_delay is the
# node default (0.5 s; the default scenario has 1.5 s). The figures of docs/torque_rate.md were
# measured on this file as it is, those of docs/hybrid.md on it with their own overrides.
# ROS 2 params file: `ilc-experiment --scenario ur5e_smooth` or any node's --params-file.
/**:
  ros__parameters:
    scenario:
      name: ur5e_smooth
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
    planner:
      grid_intervals: 1000
      effort_scale: 0.95            # 5 % torque headroom for the PD feedback
      torque_rate_limit: [30000.0]  # N m/s on every joint (0 = off): about half the largest
                                    # feed-forward step of the bang-bang plan (67.7 N m per 1 ms)
    learner:
      payload_body: tool0           # the body the hybrid mode identifies a payload on
      gamma1: 0.0
      gamma2: 0.5                   # damps the run-to-run oscillation of the time law
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
    experiment:
      iterations: 6
