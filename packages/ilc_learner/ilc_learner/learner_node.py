"""ROS 2 node ``ilc_learner``: learns the model correction alpha(s) after every run.

The shell of :class:`ilc_learner.learner_protocol.LearnerProtocol` (parameters, topics,
conversion, the protocol's actions). In: the reference on
``joint_trajectory_controller/joint_trajectory`` (``header.stamp`` = start; transient-local and
volatile publishers alike), ``joint_states`` (effort = applied torque; batches per wake-up).
Out: one ``ilc_interfaces/msg/ModelCorrection`` per learning step on ``ilc/model_correction``
(:mod:`ilc_ros_common.correction_msg`), reports on ``/diagnostics``, and with
``learner.state_file`` the newest step and the hybrid normal equations
(one file, :mod:`ilc_ros_common.state_file`) that a restarted learner goes on from.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ilc_interfaces import msg as iface
from ilc_ros_common import conversions as cv
from ilc_ros_common import state_file as sf
from ilc_ros_common import topics as tp
from ilc_ros_common.cdr_header import cdr_frame_id
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.diagnostics_contract import LEARNER_STATUS
from ilc_ros_common.joint_state_cdr import JointStateCdr
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.subscriptions import subscribe_draining
from ilc_ros_common.trajectory_cdr import cdr_to_reference
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from robot_path.parametric import ParametricError
from robot_path.params import ROBOT_PATH_PARAMS, path_from_params, robot_from_params
from robot_path.path_correction import CorrectionError
from robot_path.reference import ReferenceError
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ilc_learner import learner_params as lparams
from ilc_learner import learner_protocol as lp
from ilc_learner.differentiation import preload as preload_filters

NODE_PARAMS = lparams.NODE_PARAMS  #: the node's own parameters (its run protocol's)
CORRECTION, EQUATIONS = sf.CORRECTION_ENTRY, sf.NORMAL_EQUATIONS_ENTRY  # its state file's entries


class LearnerNode(Node):
    """The ``ilc_learner`` node; ``node_kwargs`` go to :class:`rclpy.node.Node` (e.g.
    ``context``, ``parameter_overrides``), for running it in-process."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("ilc_learner", **node_kwargs)
        p = declare_specs(self, ROBOT_PATH_PARAMS, lparams.LEARNER_PARAMS, NODE_PARAMS)
        self.robot = robot_from_params(p)
        self.learner = lparams.learner_from_params(p, self.robot, path_from_params(p, self.robot))
        self.protocol = lparams.protocol_from_params(p, self.learner)
        self.names = self.robot.joint_names
        self.state_file = Path(p["learner.state_file"]) if p["learner.state_file"] else None
        self.pub_corr = self.create_publisher(iface.ModelCorrection, tp.CORRECTION_TOPIC,
                                              tp.CORRECTION_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, tp.DIAGNOSTICS_TOPIC,
                                              tp.DIAGNOSTICS_QOS)
        self._do(self._load_state())
        create_open_subscription(self, JointTrajectory, tp.TRAJECTORY_TOPIC, self._on_trajectory,
                                 tp.TRAJECTORY_QOS, raw=True)
        self.create_subscription(iface.ModelCorrection, tp.CORRECTION_TOPIC, self._on_correction,
                                 tp.CORRECTION_QOS)
        # The reader queue holds as much as the buffer: a lagging learner loses no joint state.
        reader_qos = copy.copy(tp.JOINT_STATES_QOS)
        reader_qos.depth = max(tp.JOINT_STATES_QOS.depth, self.protocol.buffer.maxlen)
        self.js_cdr = JointStateCdr(self.names)  # the simulator's layout, read at fixed offsets
        subscribe_draining(self, JointState, tp.JOINT_STATES_TOPIC, self._on_joint_state,
                           reader_qos, raw=True)
        # Deadlines on the steady clock: a run whose /clock stopped must still be refused.
        self.create_timer(0.1, lambda: self._do(self.protocol.tick(time.monotonic())),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"learner ready: robot '{self.robot.name}', {self.learner.grid.size}"
                               f" path samples, objective {self.learner.objective}")
        preload_filters()  # scipy.signal, off the start-up path (imported by the first run)

    previous = property(lambda self: self.protocol.previous, doc="The newest correction known.")
    pending = property(lambda self: self.protocol.pending, doc="The run waiting for its samples.")

    def _load_state(self) -> list[lp.Action]:
        if self.state_file is None:
            return []
        try:
            state = sf.load_states(self.state_file, {CORRECTION: iface.ModelCorrection,
                                                     EQUATIONS: Float64MultiArray})
            if not state or CORRECTION not in state:
                return []
            step = msg_to_model_correction(state[CORRECTION])
        except (sf.StateFileError, CorrectionError, ParametricError) as e:  # damaged: go on
            return self.protocol.error(f"ignoring learner.state_file: {e}")
        equations, problem = None, f"{self.state_file} holds no normal equations"
        if EQUATIONS in state:
            try:
                equations = cv.msg_to_normal_equations(state[EQUATIONS])
            except ParametricError as e:
                problem = str(e)
        return self.protocol.resume(step.alpha, str(self.state_file), equations, problem)

    def _on_correction(self, msg: iface.ModelCorrection) -> None:
        try:
            self._do(self.protocol.correction_seen(msg_to_model_correction(msg).alpha))
        except (CorrectionError, ParametricError):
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
        if tuple(msg.name) != self.names:
            self._do(self.protocol.other_joints(list(msg.name)))
            return
        self._do(self.protocol.joint_states(
            ((cv.time_to_seconds(msg.header.stamp), msg.position, msg.velocity, msg.effort),)))

    def _do(self, actions: list[lp.Action]) -> None:
        """Carry out the protocol's actions, in order."""
        for a in actions:
            if isinstance(a, lp.Publish):
                self.pub_corr.publish(model_correction_to_msg(a.correction, a.stamp))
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
        state = {CORRECTION: model_correction_to_msg(a.correction, a.stamp)}
        if a.equations is not None:
            state[EQUATIONS] = cv.normal_equations_to_msg(a.equations)
        try:
            sf.save_states(self.state_file, state)
        except OSError as e:
            self._do(self.protocol.error(f"cannot write learner.state_file {self.state_file}: {e}"))


def main(args: list[str] | None = None) -> None:
    # The events executor: the learner wakes for every batch of joint states.
    raise SystemExit(run_node(LearnerNode, args, events_executor=True))


if __name__ == "__main__":
    main()
