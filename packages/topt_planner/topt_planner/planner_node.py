"""ROS 2 node ``topt_planner``: plans the time-optimal reference with the corrected model T + alpha.

Plans iteration 0 (alpha = 0) on start, then re-plans on every model correction tied to the
iteration it last published (``layout.data_offset``); older ones are ignored, newer ones
rejected. In ``learner.mode: hybrid`` it plans with nominal + identified + alpha: it waits
until the identified parameters of the same iteration (``ilc/identified_parameters``) are in
as well. With ``experiment.safe_start`` the first iterations use scaled-down limits
(:mod:`topt_planner.iteration_planner`). Publishes the
reference on ``joint_trajectory_controller/joint_trajectory`` (reliable, transient local) with
``header.stamp`` = start time (now + ``planner.start_delay`` on the node clock, sim time under
``use_sim_time``), and a status per solve on ``/diagnostics``. A failed solve or a rejected
correction is logged and reported; no trajectory is published then. With
``planner.max_iterations`` K > 0 the planner publishes iterations 0 .. K-1 only (the runner
sets it to the experiment's iteration limit, so that no extra run starts while it stops).
"""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.conversions import (
    diagnostic_msg,
    msg_to_correction,
    msg_to_parametric,
)
from ilc_ros_common.diagnostics_contract import (
    DURATION_KEY,
    ITERATION_KEY,
    PLAN_TIME_KEY,
    PLANNER_STATUS,
)
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.topics import (
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    IDENTIFIED_QOS,
    IDENTIFIED_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from ilc_ros_common.trajectory_cdr import reference_to_cdr
from rclpy.node import Node
from robot_path.parametric import LEARNER_MODES, MODE_PARAMS, ParametricCorrection, ParametricError
from robot_path.params import (
    ROBOT_PATH_PARAMS,
    ParamsError,
    ParamSpec,
    path_from_params,
    robot_from_params,
    scenario_name,
)
from robot_path.path_correction import CorrectionError
from robot_path.reference import JointReference
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from topt_planner.iteration_planner import (
    SAFE_START_PARAMS,
    IterationPlanner,
    safe_start_from_params,
)
from topt_planner.planner_params import PLANNER_PARAMS, planner_settings_from_params

NODE_PARAMS = (
    ParamSpec("planner.start_delay", 0.5,
              "time from publishing a reference to its start (header.stamp), s"),
    ParamSpec("planner.wait_for_subscribers", 1,
              "subscribers the reference topic needs before iteration 0 is published"),
    ParamSpec("planner.max_iterations", 0,
              "iterations planned and published at most (0: no limit)"),
)


class PlannerNode(Node):
    """Thin adapter around :class:`TimeOptimalPlanner`."""

    def __init__(self, **node_kwargs: Any) -> None:
        """``node_kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``,
        ``parameter_overrides``), for running the node in-process."""
        super().__init__("topt_planner", **node_kwargs)
        self.params: dict[str, Any] = declare_specs(self, ROBOT_PATH_PARAMS, PLANNER_PARAMS,
                                                    NODE_PARAMS, MODE_PARAMS, SAFE_START_PARAMS)
        self.robot = robot_from_params(self.params)
        self.path = path_from_params(self.params, self.robot)
        self.hybrid = self.params["learner.mode"] == "hybrid"
        if self.params["learner.mode"] not in LEARNER_MODES:
            raise ParamsError(f"learner.mode must be one of {list(LEARNER_MODES)}, got "
                              f"'{self.params['learner.mode']}'")
        self.planner = IterationPlanner(self.robot, self.path,
                                        planner_settings_from_params(self.params),
                                        safe_start_from_params(self.params))
        #: hybrid mode: identified parameters by iteration, and a correction waiting for them
        self.identified: dict[int, ParametricCorrection] = {}
        self._waiting = None
        self.start_delay = float(self.params["planner.start_delay"])
        self.min_subscribers = int(self.params["planner.wait_for_subscribers"])
        self.max_iterations = int(self.params["planner.max_iterations"])
        self.scenario = scenario_name(self.params)
        self.pub_traj = self.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.create_subscription(Float64MultiArray, CORRECTION_TOPIC, self._on_correction,
                                 CORRECTION_QOS)
        self.create_subscription(Float64MultiArray, IDENTIFIED_TOPIC, self._on_identified,
                                 IDENTIFIED_QOS)
        self.iteration = 0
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
        if self.hybrid and corr.iteration not in self.identified:
            self._waiting = corr  # planned when its identified parameters arrive
            return
        self._replan(corr)

    def _on_identified(self, msg: Float64MultiArray) -> None:
        try:
            ident = msg_to_parametric(msg)
            if tuple(ident.joint_names) != self.robot.joint_names:
                raise ParametricError(f"joints {list(ident.joint_names)} do not match the "
                                      f"robot's {list(self.robot.joint_names)}")
        except ParametricError as e:
            self._error(f"rejected identified parameters: {e}", self.iteration)
            return
        if not self.hybrid:
            self.get_logger().warn("ignoring identified parameters: learner.mode is not hybrid")
            return
        self.identified = {k: v for k, v in self.identified.items() if k >= self.iteration - 1}
        self.identified[ident.iteration] = ident
        waiting = self._waiting
        if waiting is not None and waiting.iteration == ident.iteration:
            self._waiting = None
            self._replan(waiting)

    def _replan(self, corr) -> None:
        iteration = corr.iteration + 1
        if 0 < self.max_iterations <= iteration:
            self.get_logger().info(f"correction {corr.iteration} received: iteration limit "
                                   f"planner.max_iterations = {self.max_iterations} reached")
            return
        try:
            result, plan_time = self._plan(corr)
        except Exception as e:  # never let a solver failure take the node down
            self._error(f"iteration {iteration}: planning failed: {type(e).__name__}: {e}",
                        iteration)
            return
        self._report(result, iteration, plan_time)
        if result.ok:  # a failed solve does not consume the iteration: a retry is planned
            self.iteration = iteration
            self._publish(result, iteration)

    def _plan(self, corr):
        """Plan and measure the wall time of the call (s), as the offline mode does."""
        iteration = 0 if corr is None else corr.iteration + 1
        ident = None if corr is None or not self.hybrid else self.identified[corr.iteration]
        t0 = time.perf_counter()
        result = self.planner.plan(iteration, corr, ident)
        return result, time.perf_counter() - t0

    def _publish(self, result, iteration: int) -> None:
        if not result.ok:
            return
        ref = JointReference.from_samples(self.robot.joint_names, result.trajectory)
        # Serialized with numpy: the same bytes as reference_to_msg + rclpy, 100x faster.
        self.pub_traj.publish(reference_to_cdr(ref, self._now_s() + self.start_delay))
        self.get_logger().info(f"iteration {iteration}: published reference, "
                               f"{ref.t.size} points, {result.duration:.4f} s")

    def _report(self, result, iteration: int, plan_time_s: float) -> None:
        if not result.ok:
            self._error(f"iteration {iteration}: planning {result.status}: {result.message}",
                        iteration)
            return
        values = {ITERATION_KEY: iteration, "status": result.status,
                  DURATION_KEY: result.duration, PLAN_TIME_KEY: plan_time_s,
                  "solve_time_s": result.solve_time_s, "scp_iterations": result.scp_iterations,
                  "grid_intervals": self.planner.settings.grid_intervals,
                  "scenario": self.scenario}
        self.pub_diag.publish(diagnostic_msg(self._now_s(), PLANNER_STATUS,
                                             self.robot.name, "ok", "solved", values))

    def _error(self, message: str, iteration: int) -> None:
        self.get_logger().error(message)
        self.pub_diag.publish(diagnostic_msg(self._now_s(), PLANNER_STATUS, self.robot.name,
                                             "error", message, {ITERATION_KEY: iteration}))


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(PlannerNode, args))


if __name__ == "__main__":
    main()
