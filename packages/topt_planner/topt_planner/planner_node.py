"""ROS 2 node ``topt_planner``: plans the time-optimal reference with the corrected model T + alpha.

Plans iteration 0 (alpha = 0) on start, then re-plans on every model correction tied to the
iteration it last published (``layout.data_offset``); older ones are ignored, newer ones
rejected. In ``learner.mode: hybrid`` it plans with nominal + identified + alpha: it waits
until the identified parameters of the same iteration (``ilc/identified_parameters``) are in
as well. With ``experiment.safe_start`` the first iterations use scaled-down limits, after a
hold at the path start in hybrid mode (:mod:`topt_planner.iteration_planner`). Publishes the
reference on ``joint_trajectory_controller/joint_trajectory`` (reliable, transient local) with
``header.stamp`` = start time (now + ``planner.start_delay`` on the node clock, sim time under
``use_sim_time``), ``header.frame_id`` = ``ilc_iteration=<k>`` (:mod:`ilc_ros_common.run_identity`),
and a status per solve on ``/diagnostics``. A failed solve or a rejected correction is logged and
reported; no trajectory is published then.

Faults (docs/faults.md): the first reference waits until the reference topic's subscribers named
in ``planner.wait_for_nodes`` are matched (any start order, any host), then
``planner.recovery_wait`` s more for a correction still held on the transient-local correction
topic: a restarted planner resumes from it (its iteration and model) instead of starting over.
A reference whose correction has not arrived ``planner.retry_timeout`` s (wall) after its
expected end is published again with a new start time (a retry, reported at WARN with
``retry`` = count), so a refused, incomplete or lost run, or a lost correction, never stalls the
loop; the deadline is dropped once the correction comes (a retry during the re-plan would cross
the next reference). Each further retry of the same iteration waits twice as long (up to 16x),
so a learner that lags behind the joint states on a loaded machine is not interrupted for good.
With ``planner.max_iterations`` K > 0 the planner publishes iterations 0 .. K-1 only (the runner
sets it to the experiment's iteration limit, so that no extra run starts while it stops).

Re-plans run on a worker thread (a torque-rate-limited plan takes seconds): the executor keeps
taking ``/clock`` meanwhile, so the start stamp is computed from the current time when the plan
is published, not from the time the correction arrived. A correction that arrives while a
re-plan is running is ignored with a warning.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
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
    RETRY_KEY,
)
from ilc_ros_common.graph import matched_subscriber_nodes
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.run_identity import iteration_tag
from ilc_ros_common.state_file import StateFileError, load_state, save_state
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
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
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

#: wall time between two "waiting for" lines of the start gate, s
WAIT_LOG_S = 5.0

NODE_PARAMS = (
    ParamSpec("planner.start_delay", 0.5,
              "time from publishing a reference to its start (header.stamp), s"),
    ParamSpec("planner.wait_for_subscribers", 1,
              "subscriber nodes the reference topic needs before iteration 0 is published"),
    ParamSpec("planner.max_iterations", 0,
              "iterations planned and published at most (0: no limit)"),
    ParamSpec("planner.wait_for_nodes", "",
              "comma-separated node names whose reference subscriptions must be matched before "
              "the first reference ('' = none)"),
    ParamSpec("planner.recovery_wait", 1.0,
              "wall time after the start gate opens to take a held correction and resume, s"),
    ParamSpec("planner.state_file", "",
              "file the last correction planned from is kept in and resumed from ('' = none)"),
    ParamSpec("planner.retry_timeout", 10.0,
              "wall time after a reference's expected end without its correction before it is "
              "published again, s (0: never)"),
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
        self._identified_msgs: dict[int, Float64MultiArray] = {}  # kept for the state file
        self.start_delay = float(self.params["planner.start_delay"])
        self.min_subscribers = int(self.params["planner.wait_for_subscribers"])
        self.max_iterations = int(self.params["planner.max_iterations"])
        self.scenario = scenario_name(self.params)
        self.wait_for_nodes = [n.strip() for n in str(self.params["planner.wait_for_nodes"])
                               .split(",") if n.strip()]
        self.recovery_wait = max(0.0, float(self.params["planner.recovery_wait"]))
        self.retry_timeout = float(self.params["planner.retry_timeout"])
        self.retries = 0
        self._attempt = 0  # retries of the iteration last published
        self._last: tuple | None = None  # (result, iteration) of the last reference published
        self._retry_deadline: float | None = None
        self._gate_open_since: float | None = None
        self._waiting_since: float | None = None  # monotonic s the start gate was first shut
        self._waiting_logged = 0.0
        self.pub_traj = self.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._sub_corr = self.create_subscription(Float64MultiArray, CORRECTION_TOPIC,
                                                  self._on_correction, CORRECTION_QOS)
        self._sub_ident = self.create_subscription(Float64MultiArray, IDENTIFIED_TOPIC,
                                                   self._on_identified, IDENTIFIED_QOS)
        self.iteration = 0
        self.started = False  # True once the first reference went out
        self._lock = threading.Lock()
        self._worker: threading.Thread | None = None
        #: (result or exception, plan time s, iteration, correction message)
        self._done: tuple | None = None
        # The worker wakes the executor when its plan is done (no polling timer: the reference
        # goes out at once, and the executor does not wake 100 times a second meanwhile).
        self._plan_done = self.create_guard_condition(self._collect_plan)
        self._pending, self._pending_time = self._plan(None)
        self._pending_iteration = 0
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.state_file = str(self.params["planner.state_file"])
        if self.state_file:
            try:  # hybrid: the identification the correction was planned with, first
                held_id = (load_state(self._identified_file, Float64MultiArray) if self.hybrid
                           else None)
                held = load_state(self.state_file, Float64MultiArray)
            except StateFileError as e:
                held_id = held = None
                self._error(f"ignoring planner.state_file: {e}", 0)
            if held_id is not None:
                self._on_identified(held_id)
            if held is not None:
                self._on_correction(held)
        self._initial_timer = self.create_timer(0.05, self._publish_initial)
        self.create_timer(0.1, self._check_retry, clock=steady)
        self.get_logger().info(
            f"planner ready: robot '{self.robot.name}', {self.robot.dof} joints, "
            f"N={self.planner.settings.grid_intervals}, iteration {self.iteration} duration "
            f"{self._pending.duration:.4f} s ({self._pending.status})")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def missing_subscribers(self) -> list[str]:
        """Nodes of ``planner.wait_for_nodes`` without a matched reference subscription (and
        ``['<k> more']`` while fewer than ``planner.wait_for_subscribers`` subscriber nodes are
        surely matched, ``ilc_ros_common.graph``: the project's nodes subscribe twice)."""
        subscriptions = self.get_subscriptions_info_by_topic(self.pub_traj.topic_name)
        present = {i.node_name for i in subscriptions}
        missing = [n for n in self.wait_for_nodes if n not in present]
        short = max(self.min_subscribers, len(self.wait_for_nodes)) - \
            matched_subscriber_nodes(self.pub_traj, subscriptions)
        if short > 0 and not missing:
            missing.append(f"{short} more")
        return missing

    def _publish_initial(self) -> None:
        """Publish the first reference once the clock runs, the configured subscribers are
        matched (with ``planner.wait_for_nodes``, a model-correction publisher too; hybrid: an
        identification publisher) and a held correction had ``planner.recovery_wait`` s to
        arrive."""
        missing = self.missing_subscribers()
        waiting = f"subscribers {', '.join(missing)}" if missing else ""
        if not waiting and self.wait_for_nodes:
            # A restarted planner resumes from the learner's held correction (hybrid: and its
            # identification), which can only arrive once the learner's publishers are matched:
            # recovery_wait counts from then.
            subs = [self._sub_corr] + ([self._sub_ident] if self.hybrid else [])
            unmatched = [sub.topic_name for sub in subs if sub.get_publisher_count() == 0]
            if unmatched:
                waiting = f"a publisher of {' and '.join(unmatched)}"
        if not waiting and self.get_parameter("use_sim_time").value and self._now_s() <= 0.0:
            waiting = "/clock"
        if waiting:
            self._gate_open_since = None
            self._say_waiting(waiting)
            return
        now = time.monotonic()
        if self._gate_open_since is None:
            self._gate_open_since = now
        if now - self._gate_open_since < self.recovery_wait:
            return
        self._initial_timer.cancel()
        self.started = True
        self._report(self._pending, self._pending_iteration, self._pending_time)
        self._publish(self._pending, self._pending_iteration)

    def _say_waiting(self, what: str) -> None:
        """Log every ``WAIT_LOG_S`` s (wall) what the first reference still waits for."""
        now = time.monotonic()
        if self._waiting_since is None:
            self._waiting_since = self._waiting_logged = now
        elif now - self._waiting_logged >= WAIT_LOG_S:
            self._waiting_logged = now
            self.get_logger().info(f"iteration {self._pending_iteration}: waiting "
                                   f"{now - self._waiting_since:.0f} s for {what}")

    def _check_retry(self) -> None:
        """Publish the last reference again when its correction is overdue."""
        if self._retry_deadline is None or time.monotonic() < self._retry_deadline:
            return
        result, iteration = self._last
        self.retries += 1
        self._attempt += 1
        waited = self.retry_timeout * 2 ** min(self._attempt - 1, 4)
        message = (f"iteration {iteration}: no model correction {waited:g} s after "
                   f"the run's expected end; publishing its reference again (retry "
                   f"{self.retries})")
        self.get_logger().warn(message)
        self.pub_diag.publish(diagnostic_msg(self._now_s(), PLANNER_STATUS,
                                             self.robot.name, "warn", message,
                                             {ITERATION_KEY: iteration, RETRY_KEY: self.retries}))
        self._publish(result, iteration, retry=True)

    def _decode(self, msg: Float64MultiArray, convert: Callable, error: type[ValueError],
                what: str) -> Any:
        """``convert(msg)`` if it decodes and is for the robot's joints; else None, reported as
        a rejected ``what``."""
        try:
            value = convert(msg)
            if tuple(value.joint_names) != self.robot.joint_names:
                raise error(f"joints {list(value.joint_names)} do not match the robot's "
                            f"{list(self.robot.joint_names)}")
        except error as e:
            self._error(f"rejected {what}: {e}", self.iteration)
            return None
        return value

    def _on_correction(self, msg: Float64MultiArray) -> None:
        corr = self._decode(msg, msg_to_correction, CorrectionError, "model correction")
        if corr is None:
            return
        if not self.started and corr.iteration >= self.iteration:
            # Before the first reference: a correction held on the topic (or in the state file)
            # means the loop ran before this planner started: resume after that iteration (in
            # hybrid mode with its identified parameters, when they were held too).
            if self.hybrid and corr.iteration not in self.identified:
                self._waiting = (corr, msg)
                return
            try:
                result, plan_time = self._plan(corr)
            except Exception as e:  # keep the plan we had; never take the node down
                self._error(f"iteration {corr.iteration + 1}: planning failed: "
                            f"{type(e).__name__}: {e}", corr.iteration + 1)
                return
            self.get_logger().info(f"resuming after iteration {corr.iteration}")
            # The first reference is this plan; a failed one is reported then, nothing published.
            self._pending, self._pending_time = result, plan_time
            self._pending_iteration = corr.iteration + 1
            self.iteration = corr.iteration + (1 if result.ok else 0)
            if result.ok:
                self._save(msg)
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
            self._waiting = (corr, msg)  # planned when its identified parameters arrive
            return
        self._replan(corr, msg)

    def _on_identified(self, msg: Float64MultiArray) -> None:
        ident = self._decode(msg, msg_to_parametric, ParametricError, "identified parameters")
        if ident is None:
            return
        if not self.hybrid:
            self.get_logger().warn("ignoring identified parameters: learner.mode is not hybrid")
            return
        self.identified = {k: v for k, v in self.identified.items() if k >= self.iteration - 1}
        self.identified[ident.iteration] = ident
        self._identified_msgs = {k: v for k, v in self._identified_msgs.items()
                                 if k in self.identified}
        self._identified_msgs[ident.iteration] = msg
        waiting = self._waiting
        if waiting is not None and waiting[0].iteration == ident.iteration:
            self._waiting = None
            if self.started:
                self._replan(*waiting)
            else:  # the held correction of a resume: its plan waits for the start gate
                self._on_correction(waiting[1])

    def _replan(self, corr, msg: Float64MultiArray) -> None:
        """Plan the iteration after correction ``corr`` (its message ``msg`` is persisted)."""
        iteration = corr.iteration + 1
        if 0 < self.max_iterations <= iteration:
            self.get_logger().info(f"correction {corr.iteration} received: iteration limit "
                                   f"planner.max_iterations = {self.max_iterations} reached")
            self._retry_deadline = None  # the last run was learned: nothing to repeat
            return
        if self._worker is not None:
            self.get_logger().warn(f"ignoring correction from iteration {corr.iteration}: "
                                   f"iteration {iteration} is being planned")
            return
        # The correction came: a retry of its run while the next one is planned would only
        # cross the next reference (and make the simulator run the old one again).
        self._retry_deadline = None
        self._worker = threading.Thread(target=self._plan_in_worker, args=(corr, msg, iteration),
                                        name="topt_planner-replan", daemon=True)
        self._worker.start()

    def _plan_in_worker(self, corr, msg: Float64MultiArray, iteration: int) -> None:
        t0 = time.perf_counter()
        try:
            result, plan_time = self._plan(corr)
        except Exception as e:  # never let a solver failure take the node down
            result, plan_time = e, time.perf_counter() - t0
        with self._lock:
            self._done = (result, plan_time, iteration, msg)
        try:
            self._plan_done.trigger()
        except Exception:  # the node was destroyed while planning (shutdown): nothing to wake
            pass

    def _collect_plan(self) -> None:
        """Report and publish a finished re-plan (on the executor thread, woken by the
        worker)."""
        with self._lock:
            done, self._done = self._done, None
        if done is None:
            return
        self._worker = None
        result, plan_time, iteration, msg = done
        if isinstance(result, Exception):
            self._error(f"iteration {iteration}: planning failed: {type(result).__name__}: "
                        f"{result}", iteration)
            return
        self._report(result, iteration, plan_time)
        if result.ok:  # a failed solve does not consume the iteration: a retry is planned
            self._save(msg)  # persisted before anything acts on the new iteration
            self.iteration = iteration
            self._publish(result, iteration)

    @property
    def _identified_file(self) -> str:
        """Where the hybrid mode keeps the identification beside ``planner.state_file``."""
        return self.state_file + ".identified"

    def _save(self, msg: Float64MultiArray) -> None:
        """Persist the correction ``msg`` planned from (and, hybrid, its identification)."""
        if not self.state_file:
            return
        try:
            ident = self._identified_msgs.get(int(msg.layout.data_offset))
            if ident is not None:
                save_state(self._identified_file, ident)
            save_state(self.state_file, msg)
        except OSError as e:
            self._error(f"cannot write planner.state_file {self.state_file}: {e}", self.iteration)

    def _plan(self, corr):
        """Plan and measure the wall time of the call (s), as the offline mode does."""
        iteration = 0 if corr is None else corr.iteration + 1
        ident = None if corr is None or not self.hybrid else self.identified.get(corr.iteration)
        t0 = time.perf_counter()
        result = self.planner.plan(iteration, corr, ident)
        return result, time.perf_counter() - t0

    def _publish(self, result, iteration: int, retry: bool = False) -> None:
        if not result.ok:
            return
        if not retry:
            self._attempt = 0
        ref = JointReference.from_samples(self.robot.joint_names, result.trajectory)
        # Serialized with numpy: the same bytes as reference_to_msg + rclpy, 100x faster.
        self.pub_traj.publish(reference_to_cdr(ref, self._now_s() + self.start_delay,
                                               frame_id=iteration_tag(iteration)))
        self._last = (result, iteration)
        wait = self.retry_timeout * 2 ** min(self._attempt, 4)  # backoff: 1x, 2x, ... 16x
        self._retry_deadline = (time.monotonic() + self.start_delay + ref.duration + wait
                                if self.retry_timeout > 0 else None)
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
