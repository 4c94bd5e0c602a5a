# Template for a torque-controlled Franka-class arm driven through ros2_control: the
# joint_trajectory_controller (JTC) claims the effort command interface, the arm compensates
# gravity itself (controller.gravity_compensation), so the feed-forward leaves gravity out
# (planner.feedforward without_gravity: counted once, by the arm); the joint_state_broadcaster
# publishes at 1 kHz, the effort in N m, with the gripper's two finger joints besides the arm's
# seven (ignored by name).
#
#   ilc-experiment --robot external --scenario franka_torque_template     # against the real arm
#   ros2 launch ilc_bringup ilc_robot.launch.py params_file:=<this file>
#
# Copy it and set robot.*, path.* and the limits for your arm (docs/deployment.md). plant.* and
# sim.* only matter when the simulator stands in for the arm's driver (robot_sim_node --ros-args
# --params-file <this file>, tests/test_external_robot.py).
/**:
  ros__parameters:
    scenario:
      name: franka_torque_template
    robot:
      description: package://example-robot-data/robots/panda_description/urdf/panda.urdf
      limits: package://robot_path/models/example_robot_data/panda_joint_limits.yaml
      joints: "panda_joint1 panda_joint2 panda_joint3 panda_joint4 panda_joint5 panda_joint6 panda_joint7"
      locked_positions: [0.04]      # m, both fingers (not controlled)
      effort_scale: [1.0]           # the Franka driver publishes N m
    path:
      # rad, 7 values per waypoint
      waypoints: [ 2.02, -1.25, -0.82, -0.89, -2.05,  0.07, -2.01,
                   1.63, -0.50, -0.80, -0.68, -0.80,  1.63, -0.58,
                  -0.89, -0.34, -1.47, -2.69,  1.64,  1.92, -0.17,
                   0.83,  1.09, -0.48, -0.91,  1.13,  0.16, -1.60,
                   1.11,  0.62, -1.39, -0.59,  1.33,  0.73, -0.71]
    controller:
      rate_hz: 1000.0               # the Franka control loop
      command_interface: effort     # the JTC claims effort: PD + feed-forward torque
      gravity_compensation: true    # the arm adds g(q) itself
      kp: [600.0, 600.0, 600.0, 600.0, 100.0, 100.0, 60.0]   # N m/rad
      kd: [40.0, 40.0, 40.0, 40.0, 6.0, 6.0, 4.0]            # N m s/rad
    planner:
      grid_intervals: 1000
      effort_scale: 0.95
      feedforward: without_gravity  # the arm compensates gravity: not counted twice
      approach_scale: 0.8
      reference_rate_hz: 100.0
      start_delay: 1.5
    learner:
      mode: hybrid
      payload_body: panda_hand_tcp
      gamma1: 0.0
      gamma2: 0.5
      gamma3: 2.0
      cutoff_hz: 40.0
      grid_samples: 201
      max_gap: 0.01
      period_tolerance: 0.25
      max_tracking_error: 0.1       # rad: a run lagging more did not run as planned: refused
    experiment:
      iterations: 6
      safe_start: true
      safe_start_effort: [0.5, 0.85]
      safe_start_velocity: [0.2, 0.85]
      safe_start_hold: 2.0
      safe_start_hold_effort: [0.9, 0.85]
      start_tolerance: 0.01
    # -- the simulator as the Franka driver (ignored by the learner and the planner) ------------
    plant:
      payload_mass: 2.0             # kg, an object at the hand's TCP
      payload_body: panda_hand_tcp
      payload_com: [0.0, 0.0, 0.0]
      payload_inertia: [0.005, 0.005, 0.005]
      damping: [1.0, 1.0, 1.0, 1.0, 0.3, 0.3, 0.3]
      frictionloss: [2.0, 2.0, 2.0, 2.0, 0.5, 0.5, 0.5]
      armature: [0.2, 0.2, 0.2, 0.2, 0.05, 0.05, 0.05]
    sim:
      realtime_factor: 1.0
      idle_rate_hz: 1000.0
      teleport_to_start: false
      joint_states_order: alphabetical
      extra_joints: [panda_finger_joint1, panda_finger_joint2]
      joint_states_rate_hz: 1000.0
      noise_q_std: 1.0e-5
      noise_qd_std: 1.0e-3
      noise_tau_std: 0.05
      seed: 3
      settle_time: 0.2
      drop_rate: 0.0
      encoder_resolution: 2.0e-5
