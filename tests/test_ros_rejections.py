"""Bad input to a running node: a specific error, logged and on /diagnostics, nothing executed or
published, and the node keeps working.

* ``robot_sim``: every rejection class of its trajectory validation (joint names, joint order,
  array sizes, non-finite values, time_from_start not increasing, last point not at rest,
  positions outside the limits, start time in the past); then a valid trajectory runs.
* ``topt_planner``: malformed model corrections (no or repeated joints, size, NaN, other
  joints, path coordinate not increasing, an identification where none is declared), one beyond
  the effort limits and one it cannot plan with (infeasible); then a valid correction is planned
  and published. In ``learner.mode: hybrid``: a malformed identification and a step without one
  are refused, a step with its identification is planned.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from ilc_ros_common.conversions import reference_to_msg, seconds_to_time
from ilc_ros_common.correction_msg import model_correction_to_msg
from ilc_ros_common.diagnostics_contract import PLANNER_STATUS, SIM_STATUS
from rclpy.parameter import Parameter
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection
from robot_path.params import load_params_file, path_from_params, robot_from_params
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference
from robot_sim.sim_node import SimNode
from topt_planner.planner_node import PlannerNode

SIM_DOMAIN_ID = 81
PLANNER_DOMAIN_ID = 82
ERROR = DiagnosticStatus.ERROR
OK = DiagnosticStatus.OK
SIM_REPORT = SIM_STATUS
PLAN_REPORT = PLANNER_STATUS


def _scenario(planar2_file):
    """(nominal robot, path) of the planar2 scenario."""
    params = load_params_file(planar2_file)
    robot = robot_from_params(params)
    return robot, path_from_params(params, robot)


def valid_reference(robot, path, duration: float = 0.4, dt: float = 1e-3) -> JointReference:
    """Rest-to-rest quintic along the first 20 % of the path, feed-forward = nominal T."""
    q0, q1 = path.q(0.0), path.q(0.2)
    t = np.arange(round(duration / dt) + 1) * dt
    s = t / duration
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    d = q1 - q0
    q, qd, qdd = q0 + p[:, None] * d, dp[:, None] * d, ddp[:, None] * d
    return JointReference(robot.joint_names, t, q, qd, qdd,
                          effort=robot.inverse_dynamics(q, qd, qdd))


def _bad_trajectories(robot):
    """(class, message substring, mutate(msg)) for every rejection class of the simulator."""
    names = list(robot.joint_names)
    upper = float(robot.limits.upper[0])

    def names_wrong(m):
        m.joint_names = ["shoulder", "elbow"]

    def order_wrong(m):
        m.joint_names = names[::-1]

    def size_positions(m):
        m.points[3].positions = [0.0, 0.0, 0.0]

    def size_effort(m):
        m.points[7].effort = [1.0]

    def nan_velocity(m):
        v = list(m.points[5].velocities)
        v[1] = math.nan
        m.points[5].velocities = v

    def time_not_increasing(m):
        m.points[4].time_from_start = copy.deepcopy(m.points[3].time_from_start)

    def not_at_rest(m):
        m.points[-1].velocities = [0.1, 0.0]

    def outside_limits(m):
        p = list(m.points[2].positions)
        p[0] = upper + 0.5
        m.points[2].positions = p

    def start_in_past(m):
        m.header.stamp = seconds_to_time(0.001)

    return [
        ("joint names", f"joint names ['shoulder', 'elbow'] do not match the controller's {names}",
         names_wrong),
        ("joint order", f"joint order {names[::-1]} differs", order_wrong),
        ("positions size", "point 3 has 3 positions, expected 2", size_positions),
        ("effort size", "point 7 has 1 effort, expected 2", size_effort),
        ("NaN", f"velocities of point 5 joint '{names[1]}' is not finite (nan)", nan_velocity),
        ("time_from_start", "time_from_start not strictly increasing at point 4",
         time_not_increasing),
        ("not at rest", f"last point is not at rest: joint '{names[0]}' velocity 0.1",
         not_at_rest),
        ("limits", f"position of point 2 joint '{names[0]}' = {upper + 0.5:.4f} rad is outside "
         "the limits", outside_limits),
        ("start in the past", "start time 0.001 s is in the past", start_in_past),
    ]


def test_simulator_rejects_every_invalid_trajectory_and_then_runs_a_valid_one(
        make_ros, planar2_file, capfd):
    robot, path = _scenario(planar2_file)
    h = make_ros(SIM_DOMAIN_ID, planar2_file)
    probe = h.probe()
    sim = h.add(SimNode(context=h.context))
    h.wait_for(lambda: probe.pub_traj.get_subscription_count() >= 1
               and sim.protocol.sim_time > 0.05, 10.0,
               "the simulator's trajectory subscription and a running clock")
    good = reference_to_msg(valid_reference(robot, path))

    for what, expected, mutate in _bad_trajectories(robot):
        msg = copy.deepcopy(good)
        mutate(msg)
        since = len(probe.snapshot(probe.statuses))
        probe.pub_traj.publish(msg)
        st = probe.wait_report(SIM_REPORT, ERROR, since, 5.0, h)
        assert st.message.startswith("rejected trajectory: "), (what, st.message)
        assert expected in st.message, (what, st.message)
        protocol = sim.protocol
        assert protocol.runs == 0 and protocol.pending is None and protocol.execution is None, what
    h.assert_alive()
    # Nothing was executed: only the idle hold pose at rest was published.
    idle = probe.snapshot(probe.joint_states)
    assert len(idle) >= 5  # the probe listened while the rejections came in
    assert all(max(abs(v) for v in js.velocity) == 0.0 for js in idle)
    assert not probe.reports(SIM_REPORT, OK)

    since = len(probe.snapshot(probe.statuses))
    n_idle = len(idle)
    probe.pub_traj.publish(good)
    done = probe.wait_report(SIM_REPORT, OK, since, 20.0, h)
    assert done.message == "run 0 done" and sim.protocol.runs == 1
    vals = probe.values(done)
    assert int(vals["samples"]) >= len(good.points)
    assert float(vals["rms_tracking_error_rad"]) < 0.05
    h.wait_for(lambda: len(probe.snapshot(probe.joint_states)) >= n_idle + int(vals["samples"]),
               5.0, "the run's joint states")
    moving = [js for js in probe.snapshot(probe.joint_states)[n_idle:]
              if max(abs(v) for v in js.velocity) > 0.05]
    assert len(moving) > 100, "the valid trajectory was not executed"
    h.assert_alive()

    err = capfd.readouterr().err
    for what, expected, _ in _bad_trajectories(robot):
        assert expected in err, f"rejection '{what}' not logged"


def _step(robot, alpha_value: float = 0.0, iteration: int = 0, m: int = 11,
          identified: ParametricCorrection | None = None):
    """The model correction message of alpha = ``alpha_value`` N m (and ``identified``)."""
    alpha = PathCorrection(np.linspace(0.0, 1.0, m), np.full((m, robot.dof), alpha_value),
                           robot.joint_names, iteration)
    return model_correction_to_msg(ModelCorrection(alpha, identified))


def _bad_corrections(robot):
    """(class, message substring, msg) for malformed / unplannable corrections."""
    names = list(robot.joint_names)
    no_joints = _step(robot)
    no_joints.joint_names = []
    twice = _step(robot)
    twice.joint_names = [names[0]] * len(names)
    short = _step(robot)
    short.alpha = list(short.alpha)[:-1]
    nan = _step(robot)
    nan.alpha[5] = math.nan
    other = _step(robot)
    other.joint_names = ["a", "b"]
    backwards = _step(robot)
    backwards.s = list(backwards.s)[::-1]
    stray = _step(robot)
    stray.payload = [1.0] * 10
    return [
        ("no joints", "model correction names no joints", no_joints),
        ("joint twice", f"model correction names joints ['{names[0]}'] more than once", twice),
        ("size", "alpha holds 21 values, expected 11 path samples x 2 joints = 22", short),
        ("NaN", "alpha of joint 'joint2' at path sample 2 (s = 0.2000) is not finite (nan)", nan),
        ("joints", f"alpha joints ['a', 'b'] do not match the robot's {names}", other),
        ("s order", "must increase strictly", backwards),
        ("stray identification", "is not identified but holds ['payload']", stray),
    ]


def test_planner_rejects_malformed_corrections_and_publishes_no_trajectory(make_ros,
                                                                           planar2_file, capfd):
    robot, _ = _scenario(planar2_file)
    h = make_ros(PLANNER_DOMAIN_ID, planar2_file)
    probe = h.probe()
    pub = probe.pub_corr
    grid = [Parameter("planner.grid_intervals", Parameter.Type.INTEGER, 100),
            Parameter("learner.mode", Parameter.Type.STRING, "alpha")]
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=grid))
    h.wait_for(lambda: probe.snapshot(probe.trajectories), 10.0, "the iteration-0 reference")
    h.wait_for(lambda: pub.get_subscription_count() >= 1, 5.0,
               "the planner's correction subscription")

    for what, expected, msg in _bad_corrections(robot):
        since = len(probe.snapshot(probe.statuses))
        pub.publish(msg)
        st = probe.wait_report(PLAN_REPORT, ERROR, since, 5.0, h)
        assert st.message.startswith("rejected model correction: "), (what, st.message)
        assert expected in st.message, (what, st.message)
        assert planner.iteration == 0, what
    # |alpha| above the effort limits: refused, never planned with.
    since = len(probe.snapshot(probe.statuses))
    pub.publish(_step(robot, alpha_value=1e3, iteration=0))
    st = probe.wait_report(PLAN_REPORT, ERROR, since, 10.0, h)
    assert st.message.startswith("rejected model correction: |alpha| of joint 'joint2'"), \
        st.message
    assert "above its effort limit" in st.message, st.message
    # A correction within the limits the planner cannot satisfy (alpha at 90 % of the limits,
    # its sign alternating along the path): error, no trajectory.
    since = len(probe.snapshot(probe.statuses))
    sign = np.where(np.arange(11) % 2, 1.0, -1.0)[:, None]
    pub.publish(model_correction_to_msg(ModelCorrection(PathCorrection(
        np.linspace(0.0, 1.0, 11), 0.9 * robot.limits.effort * sign, robot.joint_names, 0))))
    st = probe.wait_report(PLAN_REPORT, ERROR, since, 10.0, h)
    assert "planning infeasible" in st.message, st.message
    assert len(probe.snapshot(probe.trajectories)) == 1, "a trajectory was published after errors"
    assert planner.iteration == 0, "a failed solve must not consume the iteration"
    h.assert_alive()

    # A correction from a later iteration than the last published reference: rejected.
    since = len(probe.snapshot(probe.statuses))
    pub.publish(_step(robot, alpha_value=0.5, iteration=5))
    st = probe.wait_report(PLAN_REPORT, ERROR, since, 10.0, h)
    assert "tied to iteration 5, but the last reference published is iteration 0" in st.message
    assert len(probe.snapshot(probe.trajectories)) == 1

    # The retry of iteration 0 with a feasible correction is planned as iteration 1.
    since = len(probe.snapshot(probe.statuses))
    pub.publish(_step(robot, alpha_value=0.5, iteration=0))
    ok = probe.wait_report(PLAN_REPORT, OK, since, 10.0, h)
    assert probe.values(ok)["iteration"] == "1"
    h.wait_for(lambda: len(probe.snapshot(probe.trajectories)) == 2, 5.0, "the new reference")
    new = probe.snapshot(probe.trajectories)[-1]
    assert list(new.joint_names) == list(robot.joint_names) and len(new.points) > 100
    assert not probe.reports(PLAN_REPORT, ERROR, since)
    h.assert_alive()

    err = capfd.readouterr().err
    for what, expected, _ in _bad_corrections(robot):
        assert expected in err, f"rejection '{what}' not logged"
    assert "planning infeasible" in err


HYBRID_DOMAIN_ID = 84


def test_planner_in_hybrid_mode_plans_with_the_identification_of_the_step(make_ros,
                                                                          planar2_file, capfd):
    robot, _ = _scenario(planar2_file)
    h = make_ros(HYBRID_DOMAIN_ID, planar2_file)
    probe = h.probe()
    pub = probe.pub_corr
    grid = [Parameter("planner.grid_intervals", Parameter.Type.INTEGER, 100),
            Parameter("learner.mode", Parameter.Type.STRING, "hybrid")]
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=grid))
    h.wait_for(lambda: probe.snapshot(probe.trajectories), 10.0, "the iteration-0 reference")
    h.wait_for(lambda: pub.get_subscription_count() >= 1, 5.0, "the planner's subscription")
    n = robot.dof
    ident = ParametricCorrection(robot.joint_names, "tool0",
                                 np.array([1.0, 0, 0, 0, 5e-4, 0, 5e-4, 0, 0, 5e-4]),
                                 np.full(n, 0.4), np.full(n, 0.3), np.full(n, 0.01), 0)

    bad = _step(robot, 0.1, identified=ident)
    bad.payload = list(bad.payload)[:-1]
    since = len(probe.snapshot(probe.statuses))
    pub.publish(bad)
    st = probe.wait_report(PLAN_REPORT, ERROR, since, 5.0, h)
    assert st.message == ("rejected model correction: identified payload holds 9 values, "
                          "expected 10"), st.message
    # alpha of iteration 0 alone: refused, nothing planned
    since = len(probe.snapshot(probe.statuses))
    pub.publish(_step(robot, 0.1))
    st = probe.wait_report(PLAN_REPORT, ERROR, since, 5.0, h)
    assert st.message == ("rejected model correction: hybrid mode needs the identified "
                          "parameters of run 0"), st.message
    assert planner.iteration == 0 and len(probe.snapshot(probe.trajectories)) == 1
    # the step with its identification is planned with it
    since = len(probe.snapshot(probe.statuses))
    pub.publish(_step(robot, 0.1, identified=ident))
    ok = probe.wait_report(PLAN_REPORT, OK, since, 10.0, h)
    assert probe.values(ok)["iteration"] == "1"
    h.wait_for(lambda: len(probe.snapshot(probe.trajectories)) == 2, 5.0, "the new reference")
    assert planner.iteration == 1 and planner.protocol.planned_from.identified.iteration == 0
    assert not probe.reports(PLAN_REPORT, ERROR, since)
    h.assert_alive()
    assert "identified payload holds 9 values" in capfd.readouterr().err
