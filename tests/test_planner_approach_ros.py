"""The planner against a robot that publishes joint states as a driver does (domain 61).

A probe acts as the robot: joint states in alphabetical order with an extra finger joint, the
effort in the drive's unit (``robot.effort_scale``), the arm at rest at the path end. The planner
(physical runs) publishes an approach move tagged ``ilc_approach=0`` from the measured position,
and the learning reference only once the robot reports the arm at rest at the path start.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from ilc_ros_common.conversions import msg_to_reference, time_to_seconds
from ilc_ros_common.testing import RosHarness
from rclpy.parameter import Parameter
from robot_path.params import load_params_file, path_from_params, robot_from_params
from sensor_msgs.msg import JointState
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 61
DELAY = 0.5
SCALE = [2.0, 4.0]  # N m per published effort unit (a current, A)
FINGER = "finger_joint"


class Robot:
    """Joint states every 10 ms from ``node`` (alphabetical, with a finger joint), at rest at
    ``q``; :meth:`move_to` puts the arm elsewhere from a stamp on."""

    def __init__(self, h: RosHarness, names: tuple[str, ...], q: np.ndarray, tau: np.ndarray):
        self.probe = h.probe()
        self.names = names
        self.order = sorted([*names, FINGER])
        self.lock = threading.Lock()
        self.moves: list[tuple[float, np.ndarray]] = [(0.0, np.asarray(q, float))]
        self.tau = np.asarray(tau, float) / np.asarray(SCALE)
        self.probe.create_timer(0.01, self._publish)

    def now(self) -> float:
        return self.probe.get_clock().now().nanoseconds * 1e-9

    def move_to(self, q: np.ndarray, since: float) -> None:
        with self.lock:
            self.moves.append((since, np.asarray(q, float)))

    def _publish(self) -> None:
        t = self.now()
        with self.lock:
            q = [q for since, q in self.moves if since <= t][-1]
        value = dict(zip(self.names, q), **{FINGER: 0.04})
        effort = dict(zip(self.names, self.tau), **{FINGER: 0.1})
        msg = JointState(name=self.order, position=[float(value[n]) for n in self.order],
                         velocity=[0.0] * len(self.order),
                         effort=[float(effort[n]) for n in self.order])
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
        self.probe.pub_js.publish(msg)


@pytest.mark.parametrize("feedforward", ["full", "none"])
def test_an_approach_from_the_measured_position_then_the_run(make_ros, planar2_file, feedforward):
    params = load_params_file(planar2_file)
    robot_model = robot_from_params(params)
    path = path_from_params(params, robot_model)
    q_start, q_end = path.q(np.array([0.0]))[0], path.q(np.array([1.0]))[0]
    h = make_ros(DOMAIN_ID, planar2_file)
    robot = Robot(h, robot_model.joint_names, q_end, [3.0, 1.0])
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=[
        Parameter("planner.grid_intervals", Parameter.Type.INTEGER, 100),
        Parameter("learner.mode", Parameter.Type.STRING, "alpha"),
        Parameter("planner.recovery_wait", Parameter.Type.DOUBLE, 0.0),
        Parameter("planner.start_delay", Parameter.Type.DOUBLE, DELAY),
        Parameter("planner.feedforward", Parameter.Type.STRING, feedforward),
        Parameter("robot.effort_scale", Parameter.Type.DOUBLE_ARRAY, SCALE),
        Parameter("sim.teleport_to_start", Parameter.Type.BOOL, False)]))
    probe = robot.probe
    (approach,) = h.wait_for(lambda: probe.snapshot(probe.trajectories), 30.0,
                             "the approach move")
    assert approach.header.frame_id == "ilc_approach=0"
    ref = msg_to_reference(approach)
    assert np.allclose(ref.positions[0], q_end, atol=1e-12)  # from the measured position
    assert np.allclose(ref.positions[-1], q_start, atol=1e-12)
    stamp = time_to_seconds(approach.header.stamp)
    assert -1.0 < stamp - robot.now() <= DELAY  # a sample's stamp + start delay
    assert all(len(p.effort) == (robot_model.dof if feedforward == "full" else 0)
               for p in approach.points)
    end = stamp + ref.duration
    # the robot arrives at the approach's end; until then no run goes out
    robot.move_to(ref.positions[-1], end)
    h.wait_for(lambda: robot.now() > end - 0.05, 10.0, "the approach to run")
    assert [m.header.frame_id for m in probe.snapshot(probe.trajectories)] == ["ilc_approach=0"]
    run = h.wait_for(lambda: probe.snapshot(probe.trajectories)[1:], 10.0, "the run")[0]
    assert run.header.frame_id == "ilc_iteration=0"
    assert time_to_seconds(run.header.stamp) >= end + DELAY
    run_ref = msg_to_reference(run)
    assert np.allclose(run_ref.positions[0], q_start, atol=1e-12)
    if feedforward == "none":  # no effort field at all
        assert all(len(p.effort) == 0 for p in run.points) and run_ref.effort is None
    else:
        assert run_ref.effort is not None and np.abs(run_ref.effort).max() > 0
    h.assert_alive()
    assert planner.protocol.started and len(probe.snapshot(probe.trajectories)) == 2
