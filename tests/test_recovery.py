"""Restart and retry behaviour of the nodes, in-process over real DDS (issue 12 items 1, 2, 5).

* Planner: a reference whose correction does not come is published again after
  ``planner.retry_timeout`` with the same iteration tag and a WARN ``retry`` report; a planner
  started while a correction is held on the topic, or with a state file, resumes after it.
* Learner: restarted with a state file it takes that alpha as the previous one and numbers the
  next untagged reference after it; it accepts references from a volatile publisher and takes a
  tagged reference's iteration.
* Simulator: runs a reference from a volatile publisher and reports the tagged iteration.
* Recorder: numbers a run by its reference's tag and takes references from volatile publishers.
* The open subscription delivers a transient-local publication once, and every message of a
  volatile publisher.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_learner.learner_node import LearnerNode
from ilc_recording.recorder import RunRecorder
from ilc_ros_common.conversions import reference_to_msg
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.run_identity import iteration_tag, reference_iteration, tagged_iteration
from ilc_ros_common.state_file import CORRECTION_ENTRY, load_states, save_states
from ilc_ros_common.topics import TRAJECTORY_QOS, TRAJECTORY_TOPIC
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection
from robot_path.params import load_params_file, path_from_params, robot_from_params
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference
from robot_sim.sim_node import SimNode
from topt_planner.planner import TimeOptimalPlanner
from topt_planner.planner_node import PlannerNode
from topt_planner.planner_params import planner_settings_from_params
from trajectory_msgs.msg import JointTrajectory

PLANNER_DOMAIN_ID = 95
NODES_DOMAIN_ID = 96
PLAN_REPORT = "topt_planner: plan"
SIM_REPORT = "robot_sim: run"
WARN = DiagnosticStatus.WARN
OK = DiagnosticStatus.OK
VOLATILE = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def step(robot, iteration: int, value: float = 0.3, m: int = 11) -> ModelCorrectionMsg:
    """The model correction message of alpha = ``value`` N m learned from run ``iteration``."""
    return model_correction_to_msg(ModelCorrection(PathCorrection(
        np.linspace(0.0, 1.0, m), np.full((m, robot.dof), value), robot.joint_names, iteration)))


def planner_params(**extra) -> list[Parameter]:
    # alpha mode unless asked: corrections without an identification
    names = {name.replace("__", ".") for name in extra}
    out = [p for p in (Parameter("planner.grid_intervals", Parameter.Type.INTEGER, 100),
                       Parameter("planner.recovery_wait", Parameter.Type.DOUBLE, 0.5),
                       Parameter("learner.mode", Parameter.Type.STRING, "alpha"))
           if p.name not in names]
    for name, value in extra.items():
        kind = Parameter.Type.DOUBLE if isinstance(value, float) else Parameter.Type.STRING
        out.append(Parameter(name.replace("__", "."), kind, value))
    return out


def test_run_identity_tags():
    assert iteration_tag(12) == "ilc_iteration=12" and tagged_iteration("ilc_iteration=12") == 12
    assert tagged_iteration("") is None and tagged_iteration("base_link") is None
    assert reference_iteration("ilc_iteration=3", 7) == 3  # the tag wins
    assert reference_iteration("", 7) == 8 and reference_iteration("", None) == 0


def test_planner_repeats_an_unanswered_reference_and_resumes_after_a_held_correction(
        make_ros, planar2_file, tmp_path):
    robot = robot_from_params(load_params_file(planar2_file))
    h = make_ros(PLANNER_DOMAIN_ID, planar2_file)
    probe = h.probe()
    state = tmp_path / "planner.state"
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=planner_params(
        planner__retry_timeout=0.5, planner__state_file=str(state))))
    h.wait_for(lambda: len(probe.snapshot(probe.trajectories)) >= 2, 20.0,
               "the reference and its retry")
    first, again = probe.snapshot(probe.trajectories)[:2]
    assert first.header.frame_id == again.header.frame_id == "ilc_iteration=0"
    assert (again.header.stamp.sec, again.header.stamp.nanosec) > (
        first.header.stamp.sec, first.header.stamp.nanosec), "a retry starts later"
    retry = h.wait_for(lambda: probe.reports(PLAN_REPORT, WARN), 5.0, "the retry report")[0]
    assert probe.values(retry)["iteration"] == "0" and probe.values(retry)["retry"] == "1"
    assert "publishing its reference again (retry 1)" in retry.message

    # The correction answers it: iteration 1, kept in the state file.
    probe.pub_corr.publish(step(robot, 0))
    h.wait_for(lambda: planner.iteration == 1 and state.is_file(), 10.0,
               "iteration 1 planned and persisted")
    kept = load_states(state, {CORRECTION_ENTRY: ModelCorrectionMsg})[CORRECTION_ENTRY]
    assert msg_to_model_correction(kept).iteration == 0

    # A later correction is held on the topic (the probe is a transient-local publisher): a
    # planner started now resumes after it instead of starting at iteration 0.
    probe.pub_corr.publish(step(robot, 3))
    time.sleep(0.3)
    n = len(probe.snapshot(probe.trajectories))
    resumed = h.add(PlannerNode(context=h.context, parameter_overrides=planner_params()))
    h.wait_for(lambda: any(t.header.frame_id == "ilc_iteration=4"
                           for t in probe.snapshot(probe.trajectories)[n:]), 20.0,
               "the resumed planner's reference of iteration 4")
    assert resumed.iteration == 4
    assert not any(t.header.frame_id == "ilc_iteration=0"
                   for t in probe.snapshot(probe.trajectories)[n:])
    h.assert_alive()


@pytest.mark.parametrize("mode", ["alpha", "hybrid"])
def test_planner_resumes_from_its_state_file(make_ros, planar2_file, tmp_path, mode):
    robot = robot_from_params(load_params_file(planar2_file))
    state = tmp_path / "planner.state"
    kept = step(robot, 6)
    if mode == "hybrid":  # one file holds the step, its identification included
        n = robot.dof
        kept = model_correction_to_msg(ModelCorrection(
            msg_to_model_correction(kept).alpha,
            ParametricCorrection(robot.joint_names, "tool0", np.r_[0.5, np.zeros(9)],
                                 np.full(n, 0.1), np.zeros(n), np.zeros(n), 6)))
    save_states(state, {CORRECTION_ENTRY: kept})
    h = make_ros(PLANNER_DOMAIN_ID, planar2_file)
    probe = h.probe()
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=planner_params(
        planner__state_file=str(state), learner__mode=mode)))
    h.wait_for(lambda: probe.snapshot(probe.trajectories), 20.0, "the first reference")
    assert probe.snapshot(probe.trajectories)[0].header.frame_id == "ilc_iteration=7"
    assert planner.iteration == 7
    planned = planner.protocol.planned_from
    assert planned.iteration == 6 and (planned.identified is not None) == (mode == "hybrid")
    if mode == "hybrid":
        assert planned.identified.payload[0] == 0.5


def planned_reference(planar2_file) -> JointTrajectory:
    """Iteration 0 of the planar2 scenario as the planner node publishes it (untagged)."""
    params = dict(load_params_file(planar2_file), **{"planner.grid_intervals": 100})
    robot = robot_from_params(params)
    planner = TimeOptimalPlanner(robot, path_from_params(params, robot),
                                 planner_settings_from_params(params))
    result = planner.plan(None)
    assert result.ok, result.message
    return reference_to_msg(JointReference.from_samples(robot.joint_names, result.trajectory))


def test_restarted_learner_and_simulator_take_volatile_references(make_ros, planar2_file, tmp_path):
    robot = robot_from_params(load_params_file(planar2_file))
    planner_ref = planned_reference(planar2_file)
    state = tmp_path / "learner.state"
    save_states(state, {CORRECTION_ENTRY: step(robot, 2, value=0.7)})
    h = make_ros(NODES_DOMAIN_ID, planar2_file)
    probe = h.probe()
    learner = h.add(LearnerNode(context=h.context, parameter_overrides=[
        Parameter("learner.state_file", Parameter.Type.STRING, str(state))]))
    sim = h.add(SimNode(context=h.context))
    user = h.add(Node("user_node", context=h.context))  # e.g. `ros2 topic pub`: volatile
    pub = user.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, VOLATILE)
    assert learner.previous is not None and learner.previous.iteration == 2
    np.testing.assert_allclose(learner.previous.alpha, 0.7)
    # Only the volatile subscriptions of the learner and the simulator can match it.
    h.wait_for(lambda: pub.get_subscription_count() >= 2, 10.0,
               "learner and simulator subscriptions matched by a volatile publisher")
    # Untagged, from a volatile publisher: the iteration after the learner's last alpha.
    untagged = copy.deepcopy(planner_ref)
    untagged.header.frame_id = ""
    untagged.header.stamp.sec, untagged.header.stamp.nanosec = 10**6, 0
    pub.publish(untagged)
    h.wait_for(lambda: learner.pending is not None and learner.pending.iteration == 3, 10.0,
               "the learner's pending run 3")
    # Tagged, start now: the simulator runs it as iteration 9 and says so.
    tagged = copy.deepcopy(planner_ref)
    tagged.header.frame_id = "ilc_iteration=9"
    tagged.header.stamp.sec, tagged.header.stamp.nanosec = 0, 0
    since = len(probe.snapshot(probe.statuses))
    pub.publish(tagged)
    # The learner takes the tag, and refuses a stamp-0 reference as before (no start time).
    refused = h.wait_for(lambda: probe.reports("ilc_learner: correction",
                                               DiagnosticStatus.ERROR, since), 10.0,
                         "the learner's report on run 9")[0]
    assert refused.message.startswith("iteration 9: refusing to learn: reference has "
                                      "header.stamp 0"), refused.message
    done = h.wait_for(lambda: probe.reports(SIM_REPORT, OK, since), 30.0, "the run")[0]
    assert probe.values(done)["iteration"] == "9", probe.values(done)
    assert sim.protocol.iteration == 9
    h.assert_alive()


def test_open_subscription_delivers_each_publication_once(make_ros, planar2_file):
    h = make_ros(NODES_DOMAIN_ID)
    got: list[JointTrajectory] = []
    node = h.add(Node("open_listener", context=h.context))
    create_open_subscription(node, JointTrajectory, TRAJECTORY_TOPIC, got.append,
                             TRAJECTORY_QOS)
    latched = node.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
    plain = node.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, 10)  # volatile, depth 10
    h.wait_for(lambda: latched.get_subscription_count() == 2
               and plain.get_subscription_count() == 1, 10.0, "both subscriptions matched")
    msg = planned_reference(planar2_file)
    msg.header.frame_id = iteration_tag(1)
    latched.publish(msg)  # reaches both subscriptions: delivered once
    h.wait_for(lambda: len(got) == 1, 5.0, "the latched reference")
    time.sleep(0.5)
    assert len(got) == 1, "a transient-local publication was delivered twice"
    plain.publish(msg)  # a volatile publisher repeating the same message: both delivered
    h.wait_for(lambda: len(got) == 2, 5.0, "the volatile publisher's first message")
    plain.publish(msg)  # (the subscriptions keep the last reference only: one at a time)
    h.wait_for(lambda: len(got) == 3, 5.0, "the volatile publisher's second message")
    time.sleep(0.3)
    assert len(got) == 3


def test_recorder_numbers_runs_by_tag_and_takes_volatile_references(make_ros, planar2_file,
                                                                    tmp_path):
    h = make_ros(NODES_DOMAIN_ID)
    recorder = h.add(RunRecorder(tmp_path / "bags", grace=0.2, context=h.context))
    user = h.add(Node("user_node", context=h.context))
    plain = user.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, 10)
    latched = user.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
    h.wait_for(lambda: plain.get_subscription_count() >= 1
               and latched.get_subscription_count() >= 2, 10.0, "the recorder's subscriptions")
    msg = planned_reference(planar2_file)
    msg.header.frame_id = iteration_tag(5)
    plain.publish(msg)
    h.wait_for(lambda: recorder.open_iterations == [5], 5.0, "run 5 opened by a volatile "
               "publisher's tagged reference")
    msg.header.frame_id = iteration_tag(5)  # the planner repeating run 5 (new start time)
    msg.header.stamp.sec = 100
    latched.publish(msg)  # reaches both recorder subscriptions: one more run, not two
    h.wait_for(lambda: len(recorder.open_iterations) == 2, 5.0, "the repeated run 5")
    time.sleep(0.5)  # a second delivery of it would open a third file
    recorder.stop()
    names = sorted(p.name for p in (tmp_path / "bags").glob("*.mcap"))
    assert names == ["run_005.mcap", "run_005_1.mcap"], names
