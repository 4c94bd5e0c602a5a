"""The protective stop in ROS mode: the simulator stops the run, reports it at level ERROR on
/diagnostics, the learner publishes no correction from it, and the planner repeats that
run."""

from __future__ import annotations

import time

from ilc_learner.learner_node import LearnerNode
from rclpy.parameter import Parameter
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 96


def test_protective_stop_is_reported_and_not_learned(make_ros, planar2_file):
    h = make_ros(DOMAIN_ID, planar2_file)
    probe = h.probe()
    stop = [Parameter("controller.max_following_error", Parameter.Type.DOUBLE, 0.02)]
    sim = h.add(SimNode(context=h.context, parameter_overrides=stop))
    timeout = [Parameter("learner.run_timeout", Parameter.Type.DOUBLE, 1.0)]
    h.add(LearnerNode(context=h.context, parameter_overrides=h.sim_time_on() + timeout))
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    st = probe.wait_report("robot_sim: run", 2, 0, 60.0, h)
    assert st.message.startswith("run 0 aborted: protective stop at t = "), st.message
    assert "exceeds controller.max_following_error = 0.02 rad" in st.message
    assert probe.values(st)["aborted"] == "1"
    refusal = probe.wait_report("ilc_learner: correction", 2, 0, 60.0, h)
    assert "iteration 0: refusing to learn" in refusal.message
    time.sleep(0.5)
    assert not probe.snapshot(probe.corrections), "a correction was learned from a stopped run"
    # the planner repeats the refused run (the same iteration), never the next one
    tags = {t.header.frame_id for t in probe.snapshot(probe.trajectories)}
    assert tags == {"ilc_iteration=0"}, tags
    assert sim.protocol.runs >= 1
    h.assert_alive()
