# The default scenario (ur5e_payload) with the paper's correction objective: eq. 7 with plain
# 2-norms, solved as an SOCP (learner.objective: paper; docs/objective.md). Everything but the
# name and the learner weights is the default scenario's (checked by a test). The weights differ
# from the squared form's because the terms are norms, which switch a correction off rather than
# shrink it: with g3 = 2, g2 = 0.9 already keeps alpha at 0 (iteration 0's alpha_prev is 0).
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
    learner:
      objective: paper              # eq. 7 as written: plain norms, an SOCP
      gamma1: 0.0
      gamma2: 0.7                   # ||alpha - alpha_prev||: 0.9 would keep alpha at 0
      gamma3: 2.0                   # ||D alpha||: smoothness along s
      cutoff_hz: 40.0
      grid_samples: 201
    experiment:
      iterations: 6
