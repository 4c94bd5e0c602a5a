"""ROS 2 node ``ilc_learner``: learns the model correction alpha(s) after every run.

Works from what a real robot publishes: the reference on
``joint_trajectory_controller/joint_trajectory`` (its ``header.stamp`` is the start time) and
``joint_states`` (effort = applied torque). A run is the joint states stamped from the start
time to the end of the reference, plus up to ``learner.post_roll`` s of the controller holding the
last point (the zero-phase filter needs them to learn the end of the path; the offline mode uses
the whole settle time; the post-roll ends at the first gap after the reference end). Joint states
are kept in a rolling buffer, so a reference that arrives after its first samples still finds them
(e.g. when replaying a bag). A run with a gap, missing samples, wrong joints or non-finite values,
or one that does not reach the reference end within ``learner.run_timeout`` (wall s after its
expected end), is refused: logged, reported on ``/diagnostics``, nothing learned. A learned
correction is published on ``ilc/model_correction`` (``std_msgs/Float64MultiArray``, see
``ilc_ros_common.conversions``) tied to its run by ``layout.data_offset`` = iteration; its report
carries ``wall_learn_s``, the wall time of assembling the run and learning from it, s. In
``learner.mode: hybrid`` the identified parameters are published first on
``ilc/identified_parameters`` (same ``data_offset``), and the diagnostics carry them (``id.*``).
Joint states are taken in batches per executor wake-up (:mod:`ilc_ros_common.subscriptions`), so
the learner keeps up with an unpaced simulator.
"""

from __future__ import annotations

import copy
import time
from collections import deque
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.conversions import (
    correction_to_msg,
    diagnostic_msg,
    parametric_to_msg,
    time_to_seconds,
)
from ilc_ros_common.diagnostics_contract import (
    ALPHA_NORM_KEY,
    DTAU_NORM_KEY,
    ITERATION_KEY,
    LEARNER_STATUS,
    WALL_LEARN_KEY,
)
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.subscriptions import subscribe_draining
from ilc_ros_common.topics import (
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    IDENTIFIED_QOS,
    IDENTIFIED_TOPIC,
    JOINT_STATES_QOS,
    JOINT_STATES_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from ilc_ros_common.trajectory_cdr import cdr_to_reference
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from robot_path.params import (
    ROBOT_PATH_PARAMS,
    ParamsError,
    ParamSpec,
    controller_period,
    path_from_params,
    robot_from_params,
)
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.reference import JointReference, ReferenceError
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ilc_learner.learner import RunRejected
from ilc_learner.learner_params import LEARNER_PARAMS, learner_from_params
from ilc_learner.run_assembly import assemble_run, select_run_samples

NODE_PARAMS = (
    ParamSpec("learner.run_timeout", 10.0,
              "wall time after a run's expected end before it is refused as incomplete, s"),
    ParamSpec("learner.buffer_seconds", 120.0, "joint-state history kept, s of samples"),
    ParamSpec("learner.post_roll", 0.2,
              "joint states after the reference end used for filtering, s (cut at a gap)"),
)


class _PendingRun:
    def __init__(self, ref: JointReference, start: float, iteration: int, deadline: float):
        self.ref = ref
        self.start = start
        self.iteration = iteration
        self.deadline = deadline


class LearnerNode(Node):
    """Thin adapter around :class:`ilc_learner.learner.ModelCorrectionLearner`."""

    def __init__(self, **node_kwargs: Any) -> None:
        """``node_kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``,
        ``parameter_overrides``), for running the node in-process."""
        super().__init__("ilc_learner", **node_kwargs)
        self.params: dict[str, Any] = declare_specs(self, ROBOT_PATH_PARAMS, LEARNER_PARAMS,
                                                    NODE_PARAMS)
        self.robot = robot_from_params(self.params)
        self.path = path_from_params(self.params, self.robot)
        self.learner = learner_from_params(self.params, self.robot, self.path)
        self.dt = controller_period(self.params)
        self.timeout = float(self.params["learner.run_timeout"])
        self.post_roll = max(0.0, float(self.params["learner.post_roll"]))
        self.buffer_seconds = float(self.params["learner.buffer_seconds"])
        n_buf = int(self.buffer_seconds / self.dt)
        if n_buf < 100:
            raise ParamsError(f"learner.buffer_seconds = {self.buffer_seconds} s holds fewer than "
                              f"100 joint states at {1 / self.dt:g} Hz")
        self.names = self.robot.joint_names
        self.buffer: deque[tuple[float, list, list, list]] = deque(maxlen=n_buf)
        self.pending: _PendingRun | None = None
        self.previous: PathCorrection | None = None
        self.references = 0
        self._bad_names_reported = False
        self.pub_corr = self.create_publisher(Float64MultiArray, CORRECTION_TOPIC, CORRECTION_QOS)
        self.pub_ident = self.create_publisher(Float64MultiArray, IDENTIFIED_TOPIC,
                                               IDENTIFIED_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self._on_trajectory,
                                 TRAJECTORY_QOS, raw=True)  # read with numpy (trajectory_cdr)
        # The reader queue holds as much as the buffer: a learner lagging an unpaced simulator
        # on a loaded machine (a 60 s run is 60,000 samples) loses none, within a known bound.
        reader_qos = copy.copy(JOINT_STATES_QOS)
        reader_qos.depth = max(JOINT_STATES_QOS.depth, n_buf)
        subscribe_draining(self, JointState, JOINT_STATES_TOPIC, self._on_joint_state,
                           reader_qos)
        # Wall-time deadline, checked on the steady clock: under use_sim_time a run whose
        # /clock stopped (simulator gone) must still be refused.
        self.create_timer(0.1, self._check_timeout,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"learner ready: robot '{self.robot.name}', "
                               f"{self.learner.grid.size} path samples, objective "
                               f"{self.learner.objective}")

    def _on_trajectory(self, data: bytes) -> None:
        iteration = self.references
        self.references += 1
        if self.pending is not None:
            self._refuse(self.pending.iteration, "superseded by a new reference before the run "
                                                  "completed")
        try:
            ref, start = cdr_to_reference(data)
        except ReferenceError as e:
            self._refuse(iteration, f"unusable reference: {e}")
            return
        if start == 0.0:
            self._refuse(iteration, "reference has header.stamp 0 (start on receipt): the run's "
                                    "start time cannot be told from joint_states")
            return
        if ref.duration + self.post_roll > self.buffer_seconds:
            self._refuse(iteration, f"reference lasts {ref.duration:.3f} s, longer than the "
                                    f"joint-state history learner.buffer_seconds = "
                                    f"{self.buffer_seconds:g} s")
            return
        self.pending = _PendingRun(ref, start, iteration, time.monotonic() + ref.duration
                                   + self.post_roll + self.timeout)
        self._try_complete()

    def _on_joint_state(self, msg: JointState) -> None:
        if tuple(msg.name) != self.names:
            if not self._bad_names_reported:
                self._bad_names_reported = True
                self._error(f"joint_states names {list(msg.name)} do not match the model's "
                            f"{list(self.names)}; ignoring them", -1)
            return
        self.buffer.append((time_to_seconds(msg.header.stamp), msg.position, msg.velocity,
                            msg.effort))
        if self.pending is not None and self.buffer[-1][0] >= self._post_end(self.pending):
            self._try_complete()

    def _run_end(self, p: _PendingRun) -> float:
        """Stamp the last sample of the run proper must reach (reference end), s."""
        return p.start + p.ref.duration - 0.5 * self.dt

    def _post_end(self, p: _PendingRun) -> float:
        """Stamp that completes the post-roll, s."""
        return p.start + p.ref.duration + self.post_roll - 0.5 * self.dt

    def _try_complete(self, final: bool = False) -> None:
        """Learn from the pending run once its post-roll is in (``final``: once it reached the
        reference end, on the timeout)."""
        p = self.pending
        if p is None or not self.buffer:
            return
        need = self._run_end(p) if final else self._post_end(p)
        if self.buffer[-1][0] < need:
            return
        self.pending = None
        w0 = time.perf_counter()
        rows = select_run_samples(self.buffer, p.start, p.ref.duration, self.post_roll, self.dt,
                                  self.learner.max_gap)
        try:
            run = assemble_run(rows, self.names, p.start, p.ref.duration)
            result = self.learner.learn(run, p.ref, self.previous, p.iteration)
        except (RunRejected, CorrectionError, ValueError) as e:
            self._refuse(p.iteration, str(e))
            return
        self.previous = result.correction
        d = result.diagnostics
        values = {ITERATION_KEY: p.iteration, DTAU_NORM_KEY: result.dtau_norm,
                  ALPHA_NORM_KEY: result.alpha_norm, "samples_used": d.samples_used,
                  "alpha_change_norm": d.alpha_change_norm,
                  "reference_duration_s": d.reference_duration_s,
                  WALL_LEARN_KEY: time.perf_counter() - w0}
        if result.parametric is not None:
            values["residual_norm"] = result.residual_norm
            values.update({f"id.{k}": v for k, v in result.parametric.figures().items()})
        self.pub_diag.publish(diagnostic_msg(p.start + p.ref.duration, LEARNER_STATUS,
                                             self.robot.name, "ok", "learned", values))
        if result.parametric is not None:  # before alpha: the planner re-plans on both
            self.pub_ident.publish(parametric_to_msg(result.parametric))
        self.pub_corr.publish(correction_to_msg(result.correction))
        self.get_logger().info(f"iteration {p.iteration}: learned alpha from {d.samples_used} "
                               f"samples, |dtau| {result.dtau_norm:.3f} N m, |alpha| "
                               f"{result.alpha_norm:.3f} N m")

    def _check_timeout(self) -> None:
        p = self.pending
        if p is None or time.monotonic() <= p.deadline:
            return
        self._try_complete(final=True)  # joint states stopped after the reference end
        if self.pending is p:
            self.pending = None
            last = self.buffer[-1][0] if self.buffer else float("nan")
            self._refuse(p.iteration, f"incomplete run: joint_states end at {last:.3f} s, the "
                                      f"reference ends at {p.start + p.ref.duration:.3f} s")

    def _refuse(self, iteration: int, why: str) -> None:
        self._error(f"iteration {iteration}: refusing to learn: {why}", iteration)

    def _error(self, message: str, iteration: int) -> None:
        self.get_logger().error(message)
        stamp = self.buffer[-1][0] if self.buffer else 0.0
        self.pub_diag.publish(diagnostic_msg(stamp, LEARNER_STATUS, self.robot.name,
                                             "error", message, {ITERATION_KEY: iteration}))


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(LearnerNode, args))


if __name__ == "__main__":
    main()
