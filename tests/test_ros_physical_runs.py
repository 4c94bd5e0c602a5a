"""Physical runs in ROS: the three nodes on the shipped 2-DOF scenario (``sim.teleport_to_start``
false), the plant starting at rest at the path end (``sim.initial_path_s`` 1; domain 62).

Nothing moves the plant but references: before every learning run k the planner's start check
sees the arm away from the path start and publishes an approach move tagged ``ilc_approach=<k>``;
the simulator executes it from the plant's state and reports it as ``robot_sim: approach``; the
run starts at rest within ``experiment.start_tolerance`` of the path start; the learner learns
every run and no approach.
"""

from __future__ import annotations

import numpy as np
from ilc_experiment.ros_experiment import Monitor
from ilc_learner.learner_node import LearnerNode
from ilc_ros_common.conversions import msg_to_reference, time_to_seconds
from ilc_ros_common.diagnostics import diagnostic_values
from ilc_ros_common.diagnostics_contract import APPROACH_STATUS, LEARNER_STATUS, SIM_STATUS
from rclpy.parameter import Parameter
from robot_path.approach import REST_VELOCITY
from robot_path.params import load_params_file, path_from_params, robot_from_params
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 62
ITERATIONS = 3


def test_every_run_starts_at_the_path_start_after_an_approach(make_ros, planar2_shipped_file):
    params = load_params_file(planar2_shipped_file)
    assert not params.get("sim.teleport_to_start", False)
    robot = robot_from_params(params)
    q_start = path_from_params(params, robot).q(0.0)
    tolerance = float(params.get("experiment.start_tolerance", 0.01))
    h = make_ros(DOMAIN_ID, planar2_shipped_file)
    probe = h.probe()
    overrides = h.sim_time_on()
    monitor = h.add(Monitor(context=h.context))
    # paced at real time: the probe keeps every joint state
    sim = h.add(SimNode(context=h.context, parameter_overrides=[
        Parameter("sim.initial_path_s", Parameter.Type.DOUBLE, 1.0),
        Parameter("sim.realtime_factor", Parameter.Type.DOUBLE, 1.0)]))
    learner = h.add(LearnerNode(context=h.context, parameter_overrides=overrides))
    limit = Parameter("planner.max_iterations", Parameter.Type.INTEGER, ITERATIONS)
    h.add(PlannerNode(context=h.context, parameter_overrides=[*overrides, limit]))

    records = h.wait_for_records(monitor.collector, ITERATIONS, 180.0)
    h.assert_alive()
    assert [r.iteration for r in records[:ITERATIONS]] == list(range(ITERATIONS))
    assert learner.previous is not None and learner.previous.iteration == ITERATIONS - 1

    sent = probe.snapshot(probe.trajectories)
    tags = [m.header.frame_id for m in sent]
    runs = [i for i, tag in enumerate(tags) if tag.startswith("ilc_iteration=")]
    assert [tags[i] for i in runs] == [f"ilc_iteration={k}" for k in range(ITERATIONS)], tags
    states = probe.snapshot(probe.joint_states)
    stamps = np.array([time_to_seconds(m.header.stamp) for m in states])
    assert (np.diff(stamps) > 0).all()  # one clock, never back
    q = np.array([m.position for m in states])
    # the plant never jumps: between any two joint states (1 kHz in motions, 50 Hz idle) no
    # joint moves at twice its velocity limit (iteration 0 overshoots the limit a little; a
    # reset of 1 rad between two samples would be 1000 rad/s)
    speed = np.abs(np.diff(q, axis=0)) / np.diff(stamps)[:, None]
    assert (speed <= 2 * robot.limits.velocity).all(), speed.max(axis=0)
    for k, i in enumerate(runs):
        assert tags[i - 1] == f"ilc_approach={k}", tags  # an approach right before each run
        approach = msg_to_reference(sent[i - 1])
        assert approach.duration <= 2.0
        np.testing.assert_allclose(approach.positions[-1], q_start, atol=1e-12)
        start = time_to_seconds(sent[i].header.stamp)
        j = int(np.argmin(np.abs(stamps - start)))
        assert abs(stamps[j] - start) < 2e-3
        # run 0: the approach on the nominal model rests where the PD balances the unmodelled
        # payload (its first sample at rest decided, the arm settles a little further until the
        # start, still creeping); from run 1 on, with the identified payload, within the
        # tolerance and at rest
        allowed = tolerance if k > 0 else 2 * tolerance
        assert np.abs(q[j] - q_start).max() <= allowed, (k, q[j], q_start)
        assert np.abs(np.array(states[j].velocity)).max() <= REST_VELOCITY * allowed / tolerance
    # the simulator reports approaches apart, the learner learned runs only
    approaches = probe.reports(APPROACH_STATUS)
    assert len(approaches) >= ITERATIONS
    run_reports = [int(diagnostic_values(s)["iteration"]) for s in probe.reports(SIM_STATUS)]
    assert sorted(set(run_reports)) == list(range(ITERATIONS))
    learned = [int(diagnostic_values(s)["iteration"]) for s in probe.reports(LEARNER_STATUS, 0)]
    assert learned == list(range(ITERATIONS)), learned
    first, last = records[0], records[ITERATIONS - 1]
    assert last.rms_tracking_error_rad < first.rms_tracking_error_rad / 5
    assert sim.protocol.runs >= 2 * ITERATIONS
