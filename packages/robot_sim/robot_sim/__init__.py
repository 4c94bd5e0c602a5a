"""The simulator: MuJoCo true plant, JointTrajectoryController-style joint controller, its node.

Pure modules (no rclpy): ``true_plant`` (the robot description plus the mismatch, as MJCF and as
the oracle's pinocchio model; ``mjcf_from_model`` builds the MJCF of a URDF), ``controller``
(PD + feed-forward + saturation), ``noise`` (seeded sensor noise), ``plant``
(:class:`~robot_sim.plant.MujocoPlant`), ``sensing`` (what joint_states report), ``sim_params``
(the ``plant.*``, ``controller.*``, ``sim.*`` parameters), ``sim_protocol`` (the node's rules:
:class:`~robot_sim.sim_protocol.SimProtocol`, events in, ``sim_actions`` out). ROS: ``sim_node``
(the node) and ``sim_output`` (its publications).
"""
