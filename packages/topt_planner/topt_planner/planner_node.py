"""ROS 2 node ``topt_planner``: plans the time-optimal reference with the corrected model T + alpha.

Plans iteration 0 (alpha = 0) on start, then re-plans on every model correction tied to the
iteration it last published (``layout.data_offset``); older ones are ignored, newer ones
rejected. Publishes the
reference on ``joint_trajectory_controller/joint_trajectory`` (reliable, transient local) with
``header.stamp`` = start time (now + ``planner.start_delay`` on the node clock, sim time under
``use_sim_time``), and a status per solve on ``/diagnostics``. A failed solve or a rejected
correction is logged and reported; no trajectory is published then.

Re-plans run on a worker thread (a torque-rate-limited plan takes seconds): the executor keeps
taking ``/clock`` meanwhile, so the start stamp is computed from the current time when the plan
is published, not from the time the correction arrived. A correction that arrives while a
re-plan is running is ignored with a warning.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.conversions import (
    diagnostic_msg,
    msg_to_correction,
    reference_to_msg,
    seconds_to_time,
)
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.topics import (
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from rclpy.node import Node
from robot_path.params import (
    ROBOT_PATH_PARAMS,
    ParamSpec,
    path_from_params,
    robot_from_params,
    scenario_name,
)
from robot_path.path_correction import CorrectionError
from robot_path.reference import JointReference
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from topt_planner.planner import TimeOptimalPlanner
from topt_planner.planner_params import PLANNER_PARAMS, planner_settings_from_params

NODE_PARAMS = (
    ParamSpec("planner.start_delay", 0.5,
              "time from publishing a reference to its start (header.stamp), s"),
    ParamSpec("planner.wait_for_subscribers", 1,
              "subscribers the reference topic needs before iteration 0 is published"),
)


class PlannerNode(Node):
    """Thin adapter around :class:`TimeOptimalPlanner`."""

    def __init__(self, **node_kwargs: Any) -> None:
        """``node_kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``,
        ``parameter_overrides``), for running the node in-process."""
        super().__init__("topt_planner", **node_kwargs)
        self.params: dict[str, Any] = declare_specs(self, ROBOT_PATH_PARAMS, PLANNER_PARAMS,
                                                    NODE_PARAMS)
        self.robot = robot_from_params(self.params)
        self.path = path_from_params(self.params, self.robot)
        self.planner = TimeOptimalPlanner(self.robot, self.path,
                                          planner_settings_from_params(self.params))
        self.start_delay = float(self.params["planner.start_delay"])
        self.min_subscribers = int(self.params["planner.wait_for_subscribers"])
        self.scenario = scenario_name(self.params)
        self.pub_traj = self.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.create_subscription(Float64MultiArray, CORRECTION_TOPIC, self._on_correction,
                                 CORRECTION_QOS)
        self.iteration = 0
        self._lock = threading.Lock()
        self._worker: threading.Thread | None = None
        self._done: tuple | None = None  # (result or exception, plan time s, iteration)
        self.create_timer(0.01, self._collect_plan)
        self._pending, self._pending_time = self._plan(None)
        self._initial_timer = self.create_timer(0.05, self._publish_initial)
        self.get_logger().info(
            f"planner ready: robot '{self.robot.name}', {self.robot.dof} joints, "
            f"N={self.planner.settings.grid_intervals}, iteration 0 duration "
            f"{self._pending.duration:.4f} s ({self._pending.status})")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_initial(self) -> None:
        """Publish iteration 0 once the clock runs and a controller listens."""
        if self.pub_traj.get_subscription_count() < self.min_subscribers:
            return
        if self.get_parameter("use_sim_time").value and self._now_s() <= 0.0:
            return  # no /clock yet
        self._initial_timer.cancel()
        self._report(self._pending, 0, self._pending_time)
        self._publish(self._pending, 0)

    def _on_correction(self, msg: Float64MultiArray) -> None:
        try:
            corr = msg_to_correction(msg)
            if tuple(corr.joint_names) != self.robot.joint_names:
                raise CorrectionError(f"joints {list(corr.joint_names)} do not match the robot's "
                                      f"{list(self.robot.joint_names)}")
        except CorrectionError as e:
            self._error(f"rejected model correction: {e}", self.iteration)
            return
        if corr.iteration < self.iteration:
            self.get_logger().warn(f"ignoring correction from iteration {corr.iteration}: "
                                   f"iteration {self.iteration} is already planned")
            return
        if corr.iteration > self.iteration:
            self._error(f"rejected model correction: it is tied to iteration {corr.iteration}, "
                        f"but the last reference published is iteration {self.iteration}",
                        self.iteration)
            return
        iteration = corr.iteration + 1
        if self._worker is not None:
            self.get_logger().warn(f"ignoring correction from iteration {corr.iteration}: "
                                   f"iteration {iteration} is being planned")
            return
        self._worker = threading.Thread(target=self._plan_in_worker, args=(corr, iteration),
                                        name="topt_planner-replan", daemon=True)
        self._worker.start()

    def _plan_in_worker(self, corr, iteration: int) -> None:
        t0 = time.perf_counter()
        try:
            result, plan_time = self._plan(corr)
        except Exception as e:  # never let a solver failure take the node down
            result, plan_time = e, time.perf_counter() - t0
        with self._lock:
            self._done = (result, plan_time, iteration)

    def _collect_plan(self) -> None:
        """Timer: report and publish a finished re-plan (on the executor thread)."""
        with self._lock:
            done, self._done = self._done, None
        if done is None:
            return
        self._worker = None
        result, plan_time, iteration = done
        if isinstance(result, Exception):
            self._error(f"iteration {iteration}: planning failed: {type(result).__name__}: "
                        f"{result}", iteration)
            return
        self._report(result, iteration, plan_time)
        if result.ok:  # a failed solve does not consume the iteration: a retry is planned
            self.iteration = iteration
            self._publish(result, iteration)

    def _plan(self, corr):
        """Plan and measure the wall time of the call (s), as the offline mode does."""
        t0 = time.perf_counter()
        result = self.planner.plan(corr)
        return result, time.perf_counter() - t0

    def _publish(self, result, iteration: int) -> None:
        if not result.ok:
            return
        ref = JointReference.from_samples(self.robot.joint_names, result.trajectory)
        msg = reference_to_msg(ref)
        msg.header.stamp = seconds_to_time(self._now_s() + self.start_delay)
        self.pub_traj.publish(msg)
        self.get_logger().info(f"iteration {iteration}: published reference, "
                               f"{ref.t.size} points, {result.duration:.4f} s")

    def _report(self, result, iteration: int, plan_time_s: float) -> None:
        if not result.ok:
            self._error(f"iteration {iteration}: planning {result.status}: {result.message}",
                        iteration)
            return
        values = {"iteration": iteration, "status": result.status,
                  "duration_s": result.duration, "plan_time_s": plan_time_s,
                  "solve_time_s": result.solve_time_s, "scp_iterations": result.scp_iterations,
                  "grid_intervals": self.planner.settings.grid_intervals,
                  "scenario": self.scenario}
        self.pub_diag.publish(diagnostic_msg(self._now_s(), "topt_planner: plan",
                                             self.robot.name, "ok", "solved", values))

    def _error(self, message: str, iteration: int) -> None:
        self.get_logger().error(message)
        self.pub_diag.publish(diagnostic_msg(self._now_s(), "topt_planner: plan", self.robot.name,
                                             "error", message, {"iteration": iteration}))


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PlannerNode, args))


if __name__ == "__main__":
    main()
