"""``learner.objective: paper`` over real DDS: the three nodes in one executor learn like the
offline mode with the same objective (issue 16 item 2), and the learner node refuses a run whose
eq. 7 solve fails, naming the joint, and stays up."""

from __future__ import annotations

import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.ros_experiment import Monitor
from ilc_experiment.scenario import load_scenario
from ilc_learner.correction_socp import PaperCorrectionSolver
from ilc_learner.learner_node import LearnerNode
from rclpy.parameter import Parameter
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 88
FAIL_DOMAIN_ID = 89
ITERATIONS = 3
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")
PAPER = [Parameter("learner.objective", Parameter.Type.STRING, "paper")]


@pytest.fixture(scope="module")
def offline_paper(planar2_file):
    sc = load_scenario(str(planar2_file))
    sc.params["learner.objective"] = "paper"
    return run_offline(sc, ITERATIONS, with_oracle=False)


def test_paper_objective_over_ros_learns_like_offline(make_ros, planar2_file, offline_paper):
    h = make_ros(DOMAIN_ID, planar2_file)
    monitor = h.add(Monitor(context=h.context))
    h.add(SimNode(context=h.context))
    learner = h.add(LearnerNode(context=h.context, parameter_overrides=h.sim_time_on() + PAPER))
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    assert learner.learner.objective == "paper"
    records = h.wait_for_records(monitor.collector, ITERATIONS, 120.0)
    h.assert_alive()
    off = offline_paper.summary.iterations
    for r, o in zip(records[:ITERATIONS], off):
        for f in FIGURES:
            a, b = getattr(r, f), getattr(o, f)
            assert a == b, f"iteration {r.iteration} {f}: ROS {a!r} vs offline {b!r}"  # bit for bit
    assert records[ITERATIONS - 1].max_torque_ratio < records[0].max_torque_ratio


def test_failed_solve_is_refused_naming_the_joint(make_ros, planar2_file):
    h = make_ros(FAIL_DOMAIN_ID, planar2_file)
    monitor = h.add(Monitor(context=h.context))
    h.add(SimNode(context=h.context))
    learner = h.add(LearnerNode(context=h.context, parameter_overrides=h.sim_time_on() + PAPER))
    # a real solver that stops after one interior-point iteration: every solve fails
    learner.learner.paper_solver = PaperCorrectionSolver(learner.learner.weights,
                                                         max_iterations=1)
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    h.wait_for(lambda: monitor.collector.errors, 60.0, "the learner's error report")
    h.assert_alive()
    text = " ".join(str(e) for e in monitor.collector.errors)
    assert "iteration 0: refusing to learn" in text and "joint 'joint1' not solved" in text, text
    assert learner.previous is None  # nothing learned, nothing published
