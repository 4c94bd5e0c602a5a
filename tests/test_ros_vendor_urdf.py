"""A vendor URDF in ROS mode: the three nodes in one process on the ur5_urdf scenario (the
example-robot-data UR5 URDF as it is, joint_states at 500 Hz with jitter, drops, torque delay,
scale and bias errors and encoder quantization) reach the learning bar, with the figures of the
offline mode (issue 10: the sensing module is the same in both).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.ros_experiment import Monitor
from ilc_experiment.scenario import load_scenario, resolve_scenario
from ilc_learner.learner_node import LearnerNode
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 95
ITERATIONS = 6
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory) -> Path:
    """ur5_urdf with its runs teleported to the path start: bit for bit needs every run to
    start from the same state in both modes."""
    f = tmp_path_factory.mktemp("ur5_urdf") / "ur5_urdf.yaml"
    f.write_text(resolve_scenario("ur5_urdf").read_text().replace(
        "    sim:\n", "    sim:\n      teleport_to_start: true\n", 1))
    assert "teleport_to_start: true" in f.read_text()
    return f


@pytest.fixture(scope="module")
def offline(scenario_file):
    return run_offline(load_scenario(str(scenario_file)), ITERATIONS)


def test_ur5_urdf_learns_in_ros_mode_like_offline(make_ros, offline, scenario_file):
    h = make_ros(DOMAIN_ID, scenario_file)
    monitor = h.add(Monitor(context=h.context))
    h.add(SimNode(context=h.context))
    h.add(LearnerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    records = h.wait_for_records(monitor.collector, ITERATIONS, 300.0)
    h.assert_alive()
    recs = records[:ITERATIONS]
    for r, o in zip(recs, offline.summary.iterations):
        for f in FIGURES:
            a, b = getattr(r, f), getattr(o, f)
            assert a == b, f"iteration {r.iteration} {f}: ROS {a!r} vs offline {b!r}"  # bit for bit
    # the bar: iteration 0 infeasible; within 5 iterations limits kept, error / 10, T within 2 %
    first, t_star = recs[0], offline.summary.oracle.duration_s
    assert first.max_torque_ratio > 1.0 and first.saturated_fraction > 0.0
    assert any(r.max_torque_ratio <= 1.0
               and r.rms_tracking_error_rad <= first.rms_tracking_error_rad / 10
               and abs(r.duration_s / t_star - 1.0) <= 0.02 for r in recs[1:6])
