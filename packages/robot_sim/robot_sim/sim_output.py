"""The simulator's publications: the protocol's joint states, /clock and reports, in order.

:class:`SimOutput` maps the :class:`~robot_sim.sim_actions.JointStates`,
:class:`~robot_sim.sim_actions.Clock` and :class:`~robot_sim.sim_actions.RunReport` actions of one
event onto the wire (:class:`ilc_ros_common.wire.StateStream`: joint states and /clock) and the
diagnostics (:class:`ilc_ros_common.diagnostics.Reporter`: ``robot_sim: run``). A report goes
out once everything before it is written, so it follows the run's last sample.

The joint-state writer keeps ``history`` messages (a whole run): a sample lost on the way (a full
transport queue while the unpaced simulator publishes tens of thousands per second) is repaired
from the writer's history.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
from ilc_ros_common.diagnostics import Reporter
from ilc_ros_common.diagnostics_contract import SIM_STATUS
from ilc_ros_common.topics import JOINT_STATES_QOS
from ilc_ros_common.wire import StateStream
from rclpy.node import Node

from robot_sim.sim_actions import Action, Clock, JointStates, RunReport


class SimOutput:
    """The publishers of ``node`` for joints ``names`` (``hardware_id`` names the robot in the
    reports; ``history``: joint states the writer keeps)."""

    def __init__(self, node: Node, names: Sequence[str], hardware_id: str, history: int) -> None:
        qos = copy.copy(JOINT_STATES_QOS)
        qos.depth = max(JOINT_STATES_QOS.depth, history)
        self.stream = StateStream(node, names, qos)
        self.reporter = Reporter(node, SIM_STATUS, hardware_id)
        self._log_error = node.get_logger().error
        self._dof = len(names)

    @property
    def subscribers(self) -> int:
        """Subscribers of joint_states now."""
        return self.stream.subscription_count

    def publish(self, actions: Sequence[Action]) -> None:
        """Publish the joint states, /clock messages and reports among ``actions``, in order."""
        rows: list[JointStates] = []
        clocks: list[tuple[int, float]] = []  # (joint state it precedes, sim time s)
        count = 0
        for action in actions:
            if isinstance(action, JointStates):
                rows.append(action)
                count += len(action.stamps_ns)
            elif isinstance(action, Clock):
                clocks.append((count, action.t))
            elif isinstance(action, RunReport):
                self._samples(rows, clocks)
                rows, clocks, count = [], [], 0
                error = self.stream.drain()
                if error is not None:
                    self._log_error(f"publishing joint_states or /clock failed: "
                                    f"{type(error).__name__}: {error}")
                self.reporter.report(action.level, action.message, action.values, action.stamp,
                                     action.name)
        self._samples(rows, clocks)

    def _samples(self, rows: list[JointStates], clocks: list[tuple[int, float]]) -> None:
        """One batch of joint states with the /clock messages between them."""
        if len(rows) == 1:
            a = rows[0]
            self.stream.samples(a.stamps_ns, a.position, a.velocity, a.effort, clocks)
        elif rows:
            self.stream.samples(*(np.concatenate([getattr(a, f) for a in rows]) for f in
                                  ("stamps_ns", "position", "velocity", "effort")), clocks)
        elif clocks:
            empty = np.empty((0, self._dof))
            self.stream.samples(np.empty(0, np.int64), empty, empty, empty, clocks)

    def close(self) -> None:
        """Publish what is queued and stop the writer."""
        self.stream.close()
