"""ROS 2 node ``ilc_learner``: learns the model correction alpha(s) after every run.

The shell of :class:`ilc_learner.learner_protocol.LearnerProtocol` (parameters, topics,
conversion, the protocol's actions). In, through :mod:`ilc_ros_common.wire`: the reference on
``joint_trajectory_controller/joint_trajectory`` (``header.stamp`` = start; transient-local and
volatile publishers alike), ``joint_states`` (the model's joints in its order, or a driver's
order with extra joints; effort in the unit ``robot.effort_scale`` turns into N m).
Out: one ``ilc_interfaces/msg/ModelCorrection`` per learning step on ``ilc/model_correction``
(:mod:`ilc_ros_common.correction_msg`), reports on ``/diagnostics``
(:class:`ilc_ros_common.diagnostics.Reporter`), and with ``learner.state_file`` the newest step
and the hybrid normal equations (one file, :mod:`ilc_ros_common.state_file`) that a restarted
learner goes on from.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

from ilc_interfaces import msg as iface
from ilc_ros_common import conversions as cv
from ilc_ros_common import state_file as sf
from ilc_ros_common import topics as tp
from ilc_ros_common import wire
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.diagnostics import Reporter
from ilc_ros_common.diagnostics_contract import LEARNER_STATUS
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.protocol_actions import write_log
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from robot_path.parametric import ParametricError
from robot_path.params import ROBOT_PATH_PARAMS, path_from_params, robot_from_params
from robot_path.path_correction import CorrectionError
from robot_path.reference import ReferenceError
from std_msgs.msg import Float64MultiArray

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
        self.protocol = proto = lparams.protocol_from_params(p, self.learner)
        self.state_file = Path(p["learner.state_file"]) if p["learner.state_file"] else None
        self.pub_corr = self.create_publisher(iface.ModelCorrection, tp.CORRECTION_TOPIC,
                                              tp.CORRECTION_QOS)
        self.reporter = Reporter(self, LEARNER_STATUS, self.robot.name)
        self._do(self._load_state())
        wire.subscribe_references(self, self._on_reference)
        self.create_subscription(iface.ModelCorrection, tp.CORRECTION_TOPIC, self._on_correction,
                                 tp.CORRECTION_QOS)
        # The reader queue holds as much as the buffer: a lagging learner loses no joint state.
        reader_qos = copy.copy(tp.JOINT_STATES_QOS)
        reader_qos.depth = max(tp.JOINT_STATES_QOS.depth, proto.buffer.maxlen)
        wire.subscribe_joint_states(
            self, self.robot.joint_names, lambda *s: self._do(proto.joint_states((s,))),
            reader_qos, on_named=lambda names, *s: self._do(proto.driver_joint_states(names,
                                                                                      (s,))))
        # Deadlines on the steady clock: a run whose /clock stopped must still be refused.
        self.create_timer(0.1, lambda: self._do(proto.tick(time.monotonic())),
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

    def _on_reference(self, incoming: wire.IncomingReference) -> None:
        try:
            ref, start, problem = *incoming.decode(), ""
        except ReferenceError as e:
            ref, start, problem = None, 0.0, str(e)
        self._do(self.protocol.reference(ref, start, incoming.frame_id, time.monotonic(),
                                         problem))

    def _do(self, actions: list[lp.Action]) -> None:
        """Carry out the protocol's actions, in order."""
        for a in actions:
            if isinstance(a, lp.Publish):
                self.pub_corr.publish(model_correction_to_msg(a.correction, a.stamp))
            elif isinstance(a, lp.Report):  # logged too at warn and error
                self.reporter.report(a.level, a.message, a.values, a.stamp)
            elif isinstance(a, lp.Persist):
                self._save_state(a)
            else:
                write_log(self.get_logger(), a)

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
