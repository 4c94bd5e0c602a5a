"""The simulator's publications: joint states, /clock and diagnostics, in the protocol's order.

:class:`SimOutput` publishes the :class:`~robot_sim.sim_protocol.JointStates`,
:class:`~robot_sim.sim_protocol.Clock` and :class:`~robot_sim.sim_protocol.Report` actions of one
event in order. How is its own business: joint states and /clock go out as CDR bytes written
from a template (:mod:`ilc_ros_common.joint_state_cdr`) by a publish thread of their own
(:mod:`ilc_ros_common.publish_thread`), which writes while the next steps are computed; a report
is published once everything before it is out, so it follows the run's last sample. At most
:data:`PUBLISH_BACKLOG` messages wait: the stepping does not run far ahead of the writes.

The joint-state writer keeps ``history`` messages (a whole run): a sample lost on the way (a full
transport queue while the unpaced simulator publishes tens of thousands per second) is repaired
from the writer's history.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.conversions import diagnostic_msg
from ilc_ros_common.joint_state_cdr import JointStateCdr, clock_cdr
from ilc_ros_common.publish_thread import PublishThread
from ilc_ros_common.topics import (
    CLOCK_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_QOS,
    JOINT_STATES_TOPIC,
)
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from robot_sim.sim_protocol import Action, Clock, JointStates, Report

#: Joint states and /clock messages queued for writing at most.
PUBLISH_BACKLOG = 2000


class SimOutput:
    """The publishers of ``node`` for joints ``names`` (``hardware_id`` names the robot in the
    reports; ``history``: joint states the writer keeps); ``log_error`` gets a failed write."""

    def __init__(self, node: Node, names: Sequence[str], hardware_id: str, history: int,
                 log_error: Callable[[str], None]) -> None:
        self._hardware_id = hardware_id
        self._log_error = log_error
        js_qos = copy.copy(JOINT_STATES_QOS)
        js_qos.depth = max(JOINT_STATES_QOS.depth, history)
        self._js = node.create_publisher(JointState, JOINT_STATES_TOPIC, js_qos)
        self._clock = node.create_publisher(ClockMsg, CLOCK_TOPIC, 10)
        self._diag = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._cdr = JointStateCdr(names)
        self._writer = PublishThread("robot_sim-publish", max_pending=PUBLISH_BACKLOG)

    @property
    def subscribers(self) -> int:
        """Subscribers of joint_states now."""
        return self._js.get_subscription_count()

    @property
    def busy_s(self) -> float:
        """Wall time spent writing joint states and /clock so far, s."""
        return self._writer.busy_s

    def publish(self, actions: Sequence[Action]) -> None:
        """Publish the joint states, /clock messages and reports among ``actions``, in order."""
        batch = []
        js, clock = self._js.publish, self._clock.publish
        for action in actions:
            if isinstance(action, JointStates):
                rows = self._cdr.encode(action.stamps_ns, action.position, action.velocity,
                                        action.effort)
                batch += [(js, row.tobytes()) for row in rows]
            elif isinstance(action, Clock):
                batch.append((clock, clock_cdr(action.t)))
            elif isinstance(action, Report):
                self._writer.submit(batch)
                batch = []
                self._drain()
                self._diag.publish(diagnostic_msg(action.stamp, action.name, self._hardware_id,
                                                  action.level, action.message, action.values))
        self._writer.submit(batch)
        self._check()

    def _drain(self) -> None:
        """Wait until everything submitted is written."""
        self._writer.drain()
        self._check()

    def _check(self) -> None:
        if self._writer.error is not None:
            error, self._writer.error = self._writer.error, None
            self._log_error(f"publishing joint_states or /clock failed: "
                            f"{type(error).__name__}: {error}")

    def close(self) -> None:
        self._writer.close()
