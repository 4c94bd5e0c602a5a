"""Issue 27's goal in ROS mode: for every fixed-base arm of example-robot-data, the scenario of
``ilc-scenario new`` (seed 0, a payload) run by the three nodes gives the offline mode's figures
bit for bit, and so meets the same learning bar (``tests/test_arms.py`` runs seeds 0-2
offline, with physical runs). Bit for bit needs every run to start from the same state in both
modes, so the runs here teleport to the path start (``sim.teleport_to_start``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.ros_experiment import Monitor
from ilc_experiment.scenario import load_scenario
from ilc_learner.learner_node import LearnerNode
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from arms import ARMS, write_scenario

DOMAIN_ID = 99
ITERATIONS = 3
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")


@pytest.mark.parametrize("arm", ARMS, ids=[a.name for a in ARMS])
def test_arm_in_ros_mode_like_offline(make_ros, arm, tmp_path) -> None:
    f = write_scenario(arm, 0, tmp_path, ITERATIONS)
    teleport = "    sim:\n      teleport_to_start: true\n"
    f.write_text(f.read_text().replace("    sim:\n", teleport, 1))
    offline = run_offline(load_scenario(str(f)), ITERATIONS)
    h = make_ros(DOMAIN_ID, f)
    monitor = h.add(Monitor(context=h.context))
    h.add(SimNode(context=h.context))
    h.add(LearnerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    records = h.wait_for_records(monitor.collector, ITERATIONS, 300.0)
    h.assert_alive()
    recs = records[:ITERATIONS]
    assert len(recs) == ITERATIONS
    for r, o in zip(recs, offline.summary.iterations):
        for name in FIGURES:
            a, b = getattr(r, name), getattr(o, name)
            assert a == b, f"{arm.name} iteration {r.iteration} {name}: ROS {a!r} vs offline {b!r}"
    t_star = offline.summary.oracle.duration_s
    first = recs[0]
    assert any(r.max_torque_ratio <= 1.0 and r.saturated_fraction == 0.0
               and r.rms_tracking_error_rad <= first.rms_tracking_error_rad / 10
               and abs(r.duration_s / t_star - 1.0) <= 0.005 for r in recs[1:3])
