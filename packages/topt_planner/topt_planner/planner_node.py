"""ROS 2 node ``topt_planner``: the shell of :mod:`topt_planner.planner_protocol` (docs/faults.md).
Here: parameters, references (``ilc_ros_common.wire``), ``/diagnostics`` (reports out, the
learner's refusals in), ``ilc/model_correction``, ``joint_states`` (physical runs), the state
file and the plans on a worker thread (the executor keeps taking ``/clock`` meanwhile)."""

from __future__ import annotations

import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ilc_ros_common import topics, wire
from ilc_ros_common.conversions import time_to_seconds
from ilc_ros_common.diagnostics import Reporter, diagnostic_level, diagnostic_values
from ilc_ros_common.diagnostics_contract import PLANNER_STATUS
from ilc_ros_common.graph import matched_subscriber_nodes
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.protocol_actions import write_log
from ilc_ros_common.state_file import StateFileError
from ilc_ros_common.subscriptions import subscribe_draining
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from topt_planner import correction_transport as transport
from topt_planner import planner_params as params
from topt_planner import planner_protocol as proto
from topt_planner.planner_params import NODE_PARAMS  # noqa: F401 (the scenario's list uses it)

ERROR = diagnostic_level(DiagnosticStatus.ERROR)


class PlannerNode(Node):
    """The protocol's events from topics and timers, its actions onto topics and files."""

    def __init__(self, **node_kwargs: Any) -> None:
        """``node_kwargs`` go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``)."""
        super().__init__("topt_planner", **node_kwargs)
        p = declare_specs(self, params.NODE_SPECS)
        self.planner = params.iteration_planner_from_params(p)
        self.robot = self.planner.robot
        self.protocol = proto.PlannerProtocol(
            self.robot, params.protocol_settings_from_params(p),
            lambda c: self.planner.model_for(c and c.identified))
        self.min_subscribers = int(p["planner.wait_for_subscribers"])
        self.wait_for_nodes = [n.strip() for n in str(p["planner.wait_for_nodes"]).split(",")
                               if n.strip()]
        self.state_file = str(p["planner.state_file"])
        self.pub_traj = wire.reference_publisher(self)
        self.reporter = Reporter(self, PLANNER_STATUS, self.robot.name)
        # volatile: the learner's refusals from now on, not the history of its reports
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                 QoSProfile(depth=topics.DIAGNOSTICS_QOS.depth))
        if self.protocol.settings.start_check:  # the newest samples: the check needs one
            subscribe_draining(self, JointState, topics.JOINT_STATES_TOPIC, self._on_joint_state,
                               QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.sub_corr = transport.subscribe(
            self, lambda corr: self._do(self.protocol.correction(corr)),
            lambda what, reason: self._do(self.protocol.refuse(what, reason)))
        self._done: tuple | None = None  # (result or exception, plan time s) from the worker
        self._lock = threading.Lock()
        self._plan_done = self.create_guard_condition(self._collect_plan)
        self._do(self.protocol.start())
        try:  # the step it last planned from is resumed from like a held correction
            held = transport.load(self.state_file)
        except StateFileError as e:
            self._do(self.protocol.error(f"ignoring planner.state_file: {e}"))
        else:
            self._do(self.protocol.correction(held) if held is not None else [])
        self._gate_timer = self.create_timer(0.05, self._gate)
        self.create_timer(0.1, lambda: self._do(self.protocol.tick(time.monotonic())),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"planner ready: robot '{self.robot.name}', {self.robot.dof} "
                               f"joints, N={self.planner.settings.grid_intervals}")

    @property
    def iteration(self) -> int:
        return self.protocol.iteration

    def missing_subscribers(self) -> list[str]:
        """Nodes of ``planner.wait_for_nodes`` without a matched reference subscription (and
        ``['<k> more']`` while fewer than ``planner.wait_for_subscribers`` subscriber nodes are
        surely matched, ``ilc_ros_common.graph``: the project's nodes subscribe twice)."""
        subscriptions = self.get_subscriptions_info_by_topic(self.pub_traj.topic_name)
        missing = [n for n in self.wait_for_nodes
                   if n not in {i.node_name for i in subscriptions}]
        short = max(self.min_subscribers, len(self.wait_for_nodes)) - \
            matched_subscriber_nodes(self.pub_traj, subscriptions)
        return [*missing, f"{short} more"] if short > 0 and not missing else missing

    def _gate(self) -> None:
        """What the first reference waits for: subscribers, then (with
        ``planner.wait_for_nodes``) a correction publisher that could hold one, then /clock."""
        missing = self.missing_subscribers()
        waiting = f"subscribers {', '.join(missing)}" if missing else ""
        if not waiting and self.wait_for_nodes and self.sub_corr.get_publisher_count() == 0:
            waiting = f"a publisher of {self.sub_corr.topic_name}"
        if not waiting and self.get_parameter("use_sim_time").value and self._now_s() <= 0.0:
            waiting = "/clock"
        self._do(self.protocol.gate(waiting, time.monotonic()))
        if self.protocol.started:
            self._gate_timer.cancel()

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _do(self, actions) -> None:
        for a in actions:
            if isinstance(a, proto.Plan):
                threading.Thread(target=self._plan_in_worker, args=(a,), daemon=True,
                                 name="topt_planner-plan").start()
            elif isinstance(a, proto.Publish):
                stamp = (self._now_s() + self.protocol.settings.start_delay
                         if a.stamp is None else a.stamp)
                wire.publish_reference(self.pub_traj, a.reference, stamp, a.frame_id)
            elif isinstance(a, proto.Report):  # the Reporter logs a warning or an error
                self.reporter.report(a.level, a.message, a.values,
                                     self._now_s() if a.stamp is None else a.stamp)
            elif isinstance(a, proto.Persist):
                try:
                    transport.save(self.state_file, a.correction)
                except OSError as e:
                    self._do(self.protocol.error(f"cannot write planner.state_file "
                                                 f"{self.state_file}: {e}"))
            else:
                write_log(self.get_logger(), a)

    def _on_joint_state(self, msg: JointState) -> None:
        self._do(self.protocol.joint_state(time_to_seconds(msg.header.stamp), msg.name,
                                           msg.position, msg.velocity, time.monotonic()))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            k = proto.refused_run(st.name, diagnostic_level(st) == ERROR, diagnostic_values(st))
            if k is not None:
                self._do(self.protocol.learner_refused(k, st.message, time.monotonic()))

    def _plan_in_worker(self, plan: proto.Plan) -> None:
        done = self.planner.plan_step(plan.iteration, plan.correction)
        with self._lock:
            self._done = done
        try:
            self._plan_done.trigger()
        except Exception:  # the node was destroyed while planning (shutdown): nothing to wake
            pass

    def _collect_plan(self) -> None:
        with self._lock:
            done, self._done = self._done, None
        if done is not None:
            self._do(self.protocol.plan_finished(*done, time.monotonic()))


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PlannerNode, args))


if __name__ == "__main__":
    main()
