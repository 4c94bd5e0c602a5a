"""Torque-rate-limited learning over real DDS: the three nodes in one process on the 2-DOF
scenario with ``planner.torque_rate_limit`` on learn exactly like the offline mode, converge, and
every published reference keeps the rate limit on its 1 kHz feed-forward."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.ros_experiment import Monitor
from ilc_experiment.scenario import load_scenario
from ilc_learner.learner_node import LearnerNode
from ilc_ros_common.conversions import msg_to_reference
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode
from topt_planner.verification import torque_rate_ratio

DOMAIN_ID = 96
ITERATIONS = 4
LIMIT = 12500.0  # N m/s: half the largest feed-forward step of this scenario's bang-bang plan
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")


@pytest.fixture
def smooth_file(tmp_path, planar2_file):
    data = yaml.safe_load(planar2_file.read_text())
    data["/**"]["ros__parameters"]["planner"]["torque_rate_limit"] = [LIMIT]
    path = tmp_path / "planar2_smooth.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_rate_limited_loop_over_dds_matches_offline(make_ros, smooth_file):
    offline = run_offline(load_scenario(str(smooth_file)), ITERATIONS)
    h = make_ros(DOMAIN_ID, smooth_file)
    probe = h.probe()
    monitor = h.add(Monitor(context=h.context))
    h.add(SimNode(context=h.context))
    h.add(LearnerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    assert planner.planner.planner.rate_limit.tolist() == [LIMIT, LIMIT]
    records = h.wait_for_records(monitor.collector, ITERATIONS, 240.0)
    h.assert_alive()
    for r, o in zip(records[:ITERATIONS], offline.summary.iterations):
        for f in FIGURES:
            a, b = getattr(r, f), getattr(o, f)
            assert a == b, f"iteration {r.iteration} {f}: ROS {a!r} vs offline {b!r}"  # bit for bit
    names = planner.robot.joint_names
    refs = [msg_to_reference(m) for m in probe.snapshot(probe.trajectories)]
    assert len(refs) >= ITERATIONS
    for ref in refs:  # what the controller received keeps the limit
        assert torque_rate_ratio(ref, np.full(2, LIMIT), names).ratio <= 1.001
    first, last = records[0], records[ITERATIONS - 1]
    t_star = offline.summary.oracle.duration_s
    assert first.max_torque_ratio > 2.0 and last.max_torque_ratio <= 1.01
    assert last.rms_tracking_error_rad < first.rms_tracking_error_rad / 20
    assert abs(last.duration_s - t_star) / t_star < 0.01
