"""The three nodes in one process: one SingleThreadedExecutor on a background thread.

``robot_sim``, ``ilc_learner`` and ``topt_planner`` run the learning loop on the 2-DOF scenario
over real DDS; the runner's own monitor node collects the per-iteration figures from
``/diagnostics``. Checked: the loop converges (tracking error, torque ratio, duration towards the
oracle T*) and every ROS figure equals the offline mode's on the same scenario and seed: the nodes
(messages, stamps, joint-state assembly) add no error (issue 4, item 5), in both learner modes
(``alpha``, the paper's, and ``hybrid``: identified parameters travel on
``ilc/identified_parameters`` and the planner waits for them; the identified figures agree too),
and in hybrid mode with ``experiment.safe_start`` (iteration 0 a hold at the path start).
Also: with ``sim.wait_for_subscribers`` the simulator's clock waits for its consumers (the runner
uses it so that slow DDS discovery cannot make a node miss the first run).
"""

from __future__ import annotations

import time
from itertools import pairwise

import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.ros_experiment import Monitor
from ilc_experiment.scenario import load_scenario
from ilc_learner.learner_node import LearnerNode
from ilc_ros_common.topics import JOINT_STATES_QOS, JOINT_STATES_TOPIC
from rclpy.node import Node
from rclpy.parameter import Parameter
from robot_sim.sim_node import SimNode
from sensor_msgs.msg import JointState
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = {("alpha", False): 80, ("hybrid", False): 81, ("hybrid", True): 79}
GATE_DOMAIN_ID = 83
ITERATIONS = 4
#: Figures compared with the offline mode (plan_time_s is wall time and differs).
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")


def offline(scenario_file, mode: str, safe_start: bool = False):
    """The offline mode on the same scenario file and learner mode (with the oracle T*)."""
    scenario = load_scenario(str(scenario_file))
    scenario.params["learner.mode"] = mode
    scenario.params["experiment.safe_start"] = safe_start
    return run_offline(scenario, ITERATIONS)


@pytest.mark.parametrize(("mode", "safe_start"), list(DOMAIN_ID))
def test_three_nodes_in_one_executor_learn_like_the_offline_mode(make_ros, planar2_file, mode,
                                                                 safe_start):
    h = make_ros(DOMAIN_ID[mode, safe_start], planar2_file)
    overrides = [*h.sim_time_on(), Parameter("learner.mode", Parameter.Type.STRING, mode)]
    monitor = h.add(Monitor(context=h.context))
    sim = h.add(SimNode(context=h.context))
    learner = h.add(LearnerNode(context=h.context, parameter_overrides=overrides))
    # The planner stops one past the compared iterations (its last re-plan is checked below).
    limit = [Parameter("planner.max_iterations", Parameter.Type.INTEGER, ITERATIONS + 1),
             Parameter("experiment.safe_start", Parameter.Type.BOOL, safe_start)]
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=overrides + limit))

    records = h.wait_for_records(monitor.collector, ITERATIONS, 120.0)
    h.assert_alive()
    assert [r.iteration for r in records[:ITERATIONS]] == list(range(ITERATIONS))
    # The planner re-plans on the last correction just after the learner's report: wait for it.
    h.wait_for(lambda: planner.iteration >= ITERATIONS, 10.0, "the planner to use correction 3")
    assert sim.protocol.runs >= ITERATIONS
    assert learner.previous is not None and learner.previous.iteration >= ITERATIONS - 1
    assert not monitor.collector.warnings, monitor.collector.warnings

    ros_recs = records[:ITERATIONS]
    off = offline(planar2_file, mode, safe_start)
    off_recs = off.summary.iterations
    assert len(off_recs) == ITERATIONS
    for r, o in zip(ros_recs, off_recs):
        for f in FIGURES:
            a, b = getattr(r, f), getattr(o, f)
            # Same plant, seeds and algorithms, and both modes' stamps and time_from_start in
            # whole nanoseconds (robot_path.stamps): equal bit for bit.
            assert a == b, f"iteration {r.iteration} {f}: ROS {a!r} vs offline {b!r}"
        assert r.identified.keys() == o.identified.keys()
        assert bool(r.identified) == (mode == "hybrid")
        for k, b in o.identified.items():
            assert r.identified[k] == b, \
                f"iteration {r.iteration} identified {k}: ROS {r.identified[k]!r} vs {b!r}"
    t_star = off.summary.oracle.duration_s
    if safe_start:  # iteration 0 holds the path start; no run saturates or lags; T* by 3
        p = load_scenario(str(planar2_file)).params
        assert ros_recs[0].duration_s == pytest.approx(p["experiment.safe_start_hold"], abs=1e-9)
        # the hold's holding torques see the payload
        assert ros_recs[0].identified["payload_mass_kg"] == pytest.approx(p["plant.payload_mass"],
                                                                          rel=0.5)
        for r in ros_recs:
            assert r.saturated_fraction <= 0.01 and r.max_tracking_error_rad <= 0.05, r
        last = ros_recs[ITERATIONS - 1]
        assert last.rms_tracking_error_rad <= ros_recs[0].rms_tracking_error_rad / 10
        assert abs(last.duration_s / t_star - 1.0) <= 0.005, (last.duration_s, t_star)
        return
    if mode == "hybrid":
        # the planner re-planned with it
        assert planner.protocol.planned_from.identified.iteration == ITERATIONS - 1
        first, later = ros_recs[0], ros_recs[1:]
        assert first.saturated_fraction > 0.1  # iteration 0: the nominal model
        for r in later:  # feasible from iteration 1, within 0.5 % of T*
            assert r.max_torque_ratio <= 1.0 and r.saturated_fraction == 0.0, r
            assert abs(r.duration_s / t_star - 1.0) < 0.005, (r.duration_s, t_star)
            assert r.rms_tracking_error_rad < first.rms_tracking_error_rad / 10
        return

    # Convergence (thresholds from what the offline mode reaches on this scenario: error / 70,
    # torque ratio 4.5 -> 0.99, duration within 0.1 % of T*).
    first, last = ros_recs[0], ros_recs[-1]
    assert last.rms_tracking_error_rad < first.rms_tracking_error_rad / 20
    assert last.max_tracking_error_rad < first.max_tracking_error_rad / 20
    ratios = [r.max_torque_ratio for r in ros_recs]
    assert all(b < a for a, b in pairwise(ratios)), f"torque ratio not decreasing: {ratios}"
    assert first.max_torque_ratio > 2.0 and last.max_torque_ratio < 1.01
    assert last.saturated_fraction < 0.01 < first.saturated_fraction
    assert abs(last.duration_s - t_star) / t_star < 0.01, (last.duration_s, t_star)
    assert abs(first.duration_s - t_star) / t_star > 0.03  # learning was needed
    assert abs(last.duration_s - ros_recs[-2].duration_s) / last.duration_s < 0.01


def test_simulator_clock_waits_for_its_joint_state_subscribers(make_ros, planar2_file):
    h = make_ros(GATE_DOMAIN_ID, planar2_file)
    probe = h.probe()  # subscriber 1 of joint_states
    gate = [Parameter("sim.wait_for_subscribers", Parameter.Type.INTEGER, 2)]
    sim = h.add(SimNode(context=h.context, parameter_overrides=gate))
    time.sleep(0.5)  # 25 idle ticks
    assert not sim.protocol.clock_started and sim.protocol.sim_time == 0.0
    assert not probe.snapshot(probe.joint_states)
    second = h.add(Node("second_consumer", context=h.context))
    second.create_subscription(JointState, JOINT_STATES_TOPIC, lambda _m: None, JOINT_STATES_QOS)
    h.wait_for(lambda: probe.snapshot(probe.joint_states), 5.0, "joint states once 2 listen")
    assert sim.protocol.clock_started and sim.protocol.sim_time > 0.0
    h.assert_alive()
