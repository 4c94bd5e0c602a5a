"""ROS 2 node ``ilc_learner``: learns the model correction alpha(s) after every run.

A shell around :class:`ilc_learner.learner_protocol.LearnerProtocol` (what a run is, when it is
learned, refused or published again): parameters, topics, message conversion and the protocol's
actions. It works from what a real robot publishes: the reference on
``joint_trajectory_controller/joint_trajectory`` (``header.stamp`` = start time, taken from
transient-local and volatile publishers alike) and ``joint_states`` (effort = applied torque),
taken in batches per executor wake-up (:mod:`ilc_ros_common.subscriptions`). A learned correction
goes out on ``ilc/model_correction`` (``std_msgs/Float64MultiArray``, ``layout.data_offset`` =
iteration, :mod:`ilc_ros_common.conversions`); in ``learner.mode: hybrid`` the identified
parameters first on ``ilc/identified_parameters``. Reports go to ``/diagnostics``. With
``learner.state_file`` the newest correction is kept there (hybrid: the identification's normal
equations beside it in ``<state_file>.identification``, written first), and a restarted learner
goes on from it.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common import conversions as cv
from ilc_ros_common import topics as tp
from ilc_ros_common.cdr_header import cdr_frame_id
from ilc_ros_common.diagnostics_contract import LEARNER_STATUS
from ilc_ros_common.joint_state_cdr import JointStateCdr
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.state_file import StateFileError, load_state, save_state
from ilc_ros_common.subscriptions import subscribe_draining
from ilc_ros_common.trajectory_cdr import cdr_to_reference
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from robot_path import params as rp
from robot_path.path_correction import CorrectionError
from robot_path.reference import ReferenceError
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ilc_learner import learner_protocol as lp
from ilc_learner.differentiation import preload as preload_filters
from ilc_learner.learner_params import LEARNER_PARAMS, learner_from_params

NODE_PARAMS = (
    rp.ParamSpec("learner.run_timeout", 10.0,
              "wall time after a run's expected end before it is refused as incomplete, s"),
    rp.ParamSpec("learner.buffer_seconds", 120.0, "joint-state history kept, s of samples"),
    rp.ParamSpec("learner.post_roll", 0.2,
              "joint states after the reference end used for filtering, s (cut at a gap)"),
    rp.ParamSpec("learner.state_file", "",
              "file the last correction is kept in and resumed from ('' = none)"),
)


class LearnerNode(Node):
    """The ``ilc_learner`` node; ``node_kwargs`` go to :class:`rclpy.node.Node` (e.g.
    ``context``, ``parameter_overrides``), for running it in-process."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("ilc_learner", **node_kwargs)
        p = declare_specs(self, rp.ROBOT_PATH_PARAMS, LEARNER_PARAMS, NODE_PARAMS)
        self.robot = rp.robot_from_params(p)
        self.learner = learner_from_params(p, self.robot, rp.path_from_params(p, self.robot))
        self.protocol = lp.LearnerProtocol(
            self.learner, rp.controller_period(p), run_timeout=float(p["learner.run_timeout"]),
            buffer_seconds=float(p["learner.buffer_seconds"]),
            post_roll=float(p["learner.post_roll"]))
        self.names = self.robot.joint_names
        self.state_file = Path(p["learner.state_file"]) if p["learner.state_file"] else None
        pub = self.create_publisher
        self.pub_corr = pub(Float64MultiArray, tp.CORRECTION_TOPIC, tp.CORRECTION_QOS)
        self.pub_ident = pub(Float64MultiArray, tp.IDENTIFIED_TOPIC, tp.IDENTIFIED_QOS)
        self.pub_diag = pub(DiagnosticArray, tp.DIAGNOSTICS_TOPIC, tp.DIAGNOSTICS_QOS)
        self._do(self._load_state())
        create_open_subscription(self, JointTrajectory, tp.TRAJECTORY_TOPIC, self._on_trajectory,
                                 tp.TRAJECTORY_QOS, raw=True)
        self.create_subscription(Float64MultiArray, tp.CORRECTION_TOPIC, self._on_correction,
                                 tp.CORRECTION_QOS)
        # The reader queue holds as much as the buffer: a learner lagging an unpaced simulator
        # loses no joint state, within a known bound.
        reader_qos = copy.copy(tp.JOINT_STATES_QOS)
        reader_qos.depth = max(tp.JOINT_STATES_QOS.depth, self.protocol.buffer.maxlen)
        self.js_cdr = JointStateCdr(self.names)  # the simulator's layout, read at fixed offsets
        subscribe_draining(self, JointState, tp.JOINT_STATES_TOPIC, self._on_joint_state,
                           reader_qos, raw=True)
        # Deadlines on the steady clock: a run whose /clock stopped must still be refused.
        self.create_timer(0.1, lambda: self._do(self.protocol.tick(time.monotonic())),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"learner ready: robot '{self.robot.name}', "
                               f"{self.learner.grid.size} path samples, objective "
                               f"{self.learner.objective}")
        preload_filters()  # scipy.signal, off the start-up path (imported by the first run)

    @property
    def previous(self):
        """The newest correction known (None before any)."""
        return self.protocol.previous

    @property
    def pending(self) -> lp.PendingRun | None:
        return self.protocol.pending

    @property
    def _identification_file(self) -> Path:
        return self.state_file.with_name(self.state_file.name + ".identification")

    def _load_state(self) -> list[lp.Action]:
        if self.state_file is None:
            return []
        try:
            msg = load_state(self.state_file, Float64MultiArray)
            if msg is None:
                return []
            alpha = cv.msg_to_correction(msg)
        except (StateFileError, CorrectionError) as e:  # a damaged file must not stop us
            return self.protocol.error(f"ignoring learner.state_file: {e}")
        equations, problem = None, ""
        if self.learner.identifier is not None:
            try:
                found = load_state(self._identification_file, Float64MultiArray)
                if found is None:
                    raise StateFileError(f"{self._identification_file} does not exist")
                equations = cv.msg_to_normal_equations(found)
            except (StateFileError, ValueError) as e:
                problem = str(e)
        return self.protocol.resume(alpha, str(self.state_file), equations, problem)

    def _on_correction(self, msg: Float64MultiArray) -> None:
        try:
            self._do(self.protocol.correction_seen(cv.msg_to_correction(msg)))
        except CorrectionError:
            pass  # the planner reports malformed corrections

    def _on_trajectory(self, data: bytes) -> None:
        try:
            ref, start, problem = *cdr_to_reference(data), ""
        except ReferenceError as e:
            ref, start, problem = None, 0.0, str(e)
        self._do(self.protocol.reference(ref, start, cdr_frame_id(data), time.monotonic(),
                                         problem))

    def _on_joint_state(self, data: bytes) -> None:
        sample = self.js_cdr.decode(data)
        if sample is not None:
            self._do(self.protocol.joint_states((sample,)))
            return
        msg = deserialize_message(data, JointState)  # another layout: rclpy reads it
        self._do(self.protocol.joint_states(
            ((cv.time_to_seconds(msg.header.stamp), msg.position, msg.velocity, msg.effort),),
            msg.name))

    def _do(self, actions: list[lp.Action]) -> None:
        """Carry out the protocol's actions, in order."""
        for a in actions:
            if isinstance(a, lp.Publish):  # hybrid: the identification first
                if a.correction.identified is not None:
                    self.pub_ident.publish(cv.parametric_to_msg(a.correction.identified))
                self.pub_corr.publish(cv.correction_to_msg(a.correction.alpha))
            elif isinstance(a, lp.Report):
                self.pub_diag.publish(cv.diagnostic_msg(a.stamp, LEARNER_STATUS, self.robot.name,
                                                     a.level, a.message, a.values))
            elif isinstance(a, lp.Persist):
                self._save_state(a)
            elif a.level == "error":  # one call site per severity: rclpy requires it
                self.get_logger().error(a.text)
            elif a.level == "warn":
                self.get_logger().warn(a.text)
            else:
                self.get_logger().info(a.text)

    def _save_state(self, a: lp.Persist) -> None:
        if self.state_file is None:
            return
        try:
            if a.equations is not None:  # first: a correction has its data on disk
                save_state(self._identification_file, cv.normal_equations_to_msg(a.equations))
            save_state(self.state_file, cv.correction_to_msg(a.correction.alpha))
        except OSError as e:
            self._do(self.protocol.error(f"cannot write learner.state_file {self.state_file}: {e}"))


def main(args: list[str] | None = None) -> None:
    # The events executor: the learner wakes for every batch of joint states.
    raise SystemExit(run_node(LearnerNode, args, events_executor=True))


if __name__ == "__main__":
    main()
