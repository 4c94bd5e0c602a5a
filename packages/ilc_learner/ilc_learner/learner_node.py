"""ROS 2 node ``ilc_learner``: learns the model correction alpha(s) after every run.

Works from what a real robot publishes: the reference on
``joint_trajectory_controller/joint_trajectory`` (its ``header.stamp`` is the start time) and
``joint_states`` (effort = applied torque). A run is the joint states stamped from the start time
to the end of the reference, plus up to ``learner.post_roll`` s of the controller holding the last
point (the zero-phase filter needs them to learn the end of the path; the offline mode uses the
whole settle time; a post-roll cut short by a gap with samples after it is refused, see
:mod:`ilc_learner.run_assembly`). Joint states are kept in a rolling buffer, so a reference that
arrives after its first samples still finds them (e.g. when replaying a bag). A run with a gap,
missing samples, wrong joints or non-finite values, or one that does not reach the reference end
within ``learner.run_timeout`` (wall s after its expected end), is refused: logged, reported on
``/diagnostics``, nothing learned. A learned correction is published on ``ilc/model_correction``
(``std_msgs/Float64MultiArray``, see ``ilc_ros_common.conversions``) tied to its run by
``layout.data_offset`` = iteration; its report carries ``wall_learn_s``, the wall time of
assembling the run and learning from it, s. In ``learner.mode: hybrid`` the identified parameters
are published first on ``ilc/identified_parameters`` (same ``data_offset``), and the diagnostics
carry them (``id.*``). Joint states are taken in batches per executor wake-up
(:mod:`ilc_ros_common.subscriptions`), so the learner keeps up with an unpaced simulator.

Run identity and state (docs/faults.md): a reference's iteration is its ``header.frame_id`` tag,
else one more than the newest correction seen (:mod:`ilc_ros_common.run_identity`); references are
taken from transient-local and volatile publishers alike. The previous alpha is the newest
correction on ``ilc/model_correction`` (transient local: held by any live publisher) or in
``learner.state_file`` (written atomically after every correction), so a restarted learner goes on
where it stopped; in hybrid mode the identification's normal equations are kept beside it
(``<state_file>.identification``, written first) and its newest identification is published
again with the correction. A new reference while a run is pending replaces it (a retry, or the
planner moved on). A try of the iteration this learner last learned (a retry, or a restarted
planner's resume, that crossed its correction in flight) is not learned again (WARN on
``/diagnostics``): its correction (hybrid: and identification) is published again instead, so the
correction the planner planned the next run from stays that run's previous alpha. Joint states
that go back in time (a restarted simulator) drop the buffered samples at or after their stamp.
"""

from __future__ import annotations

import copy
import time
from collections import deque
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.cdr_header import cdr_frame_id
from ilc_ros_common.conversions import (
    correction_to_msg,
    diagnostic_msg,
    msg_to_correction,
    msg_to_normal_equations,
    normal_equations_to_msg,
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
from ilc_ros_common.joint_state_cdr import JointStateCdr
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.run_identity import reference_iteration
from ilc_ros_common.state_file import StateFileError, load_state, save_state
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
from rclpy.serialization import deserialize_message
from robot_path.parametric import ParametricError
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

from ilc_learner.differentiation import preload as preload_filters
from ilc_learner.learner import RunRejected
from ilc_learner.learner_params import LEARNER_PARAMS, learner_from_params
from ilc_learner.run_assembly import assemble_run, samples_since, select_run_samples

NODE_PARAMS = (
    ParamSpec("learner.run_timeout", 10.0,
              "wall time after a run's expected end before it is refused as incomplete, s"),
    ParamSpec("learner.buffer_seconds", 120.0, "joint-state history kept, s of samples"),
    ParamSpec("learner.post_roll", 0.2,
              "joint states after the reference end used for filtering, s (cut at a gap)"),
    ParamSpec("learner.state_file", "",
              "file the last correction is kept in and resumed from ('' = none)"),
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
        self._history: dict[int, PathCorrection] = {}  # recent corrections by iteration
        self._bad_names_reported = False
        self.state_file = Path(self.params["learner.state_file"]) if \
            self.params["learner.state_file"] else None
        self.pub_corr = self.create_publisher(Float64MultiArray, CORRECTION_TOPIC, CORRECTION_QOS)
        self.pub_ident = self.create_publisher(Float64MultiArray, IDENTIFIED_TOPIC,
                                               IDENTIFIED_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        restored = self._load_state()
        #: what was last published on ilc/identified_parameters and ilc/model_correction
        self._held: tuple[Float64MultiArray | None, Float64MultiArray] | None = None
        if self.previous is not None:
            # Held again on the transient-local topics: a planner restarted while this learner
            # was down resumes from them instead of repeating a run that was already learned
            # (hybrid: the identification of that run first, recomputed from its data).
            ident = parametric_to_msg(self.learner.identifier.solve(self.previous.iteration)) \
                if restored else None
            self._publish(ident, correction_to_msg(self.previous))
        # Raw: the reference is read with numpy (trajectory_cdr), from transient-local and
        # volatile publishers alike.
        create_open_subscription(self, JointTrajectory, TRAJECTORY_TOPIC, self._on_trajectory,
                                 TRAJECTORY_QOS, raw=True)
        self.create_subscription(Float64MultiArray, CORRECTION_TOPIC, self._on_correction,
                                 CORRECTION_QOS)
        # The reader queue holds as much as the buffer: a learner lagging an unpaced simulator
        # on a loaded machine (a 60 s run is 60,000 samples) loses none, within a known bound.
        reader_qos = copy.copy(JOINT_STATES_QOS)
        reader_qos.depth = max(JOINT_STATES_QOS.depth, n_buf)
        # Raw: the simulator's joint states are read from their CDR bytes at fixed offsets
        # (ilc_ros_common.joint_state_cdr), anything else by rclpy.
        self.js_cdr = JointStateCdr(self.names)
        subscribe_draining(self, JointState, JOINT_STATES_TOPIC, self._on_joint_state_cdr,
                           reader_qos, raw=True)
        # Wall-time deadline, checked on the steady clock: under use_sim_time a run whose
        # /clock stopped (simulator gone) must still be refused.
        self.create_timer(0.1, self._check_timeout,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"learner ready: robot '{self.robot.name}', "
                               f"{self.learner.grid.size} path samples, objective "
                               f"{self.learner.objective}")
        preload_filters()  # scipy.signal, off the start-up path (imported by the first run)

    @property
    def last_iteration(self) -> int | None:
        """Iteration of the newest correction known (None before any)."""
        return None if self.previous is None else self.previous.iteration

    def _keep(self, corr: PathCorrection) -> None:
        self._history[corr.iteration] = corr
        for k in sorted(self._history)[:-5]:
            del self._history[k]
        if self.previous is None or corr.iteration >= self.previous.iteration:
            self.previous = corr

    def previous_for(self, iteration: int) -> PathCorrection | None:
        """The alpha run ``iteration`` was planned with: the newest correction before it."""
        older = [k for k in self._history if k < iteration]
        return self._history[max(older)] if older else None

    def _adopt(self, corr: PathCorrection, source: str) -> None:
        """Keep a correction learned elsewhere (wire, state file) if it fits the robot."""
        if tuple(corr.joint_names) != self.names or corr.iteration in self._history:
            return
        newest = self.previous is None or corr.iteration > self.previous.iteration
        self._keep(corr)
        if newest:
            self.get_logger().info(f"resuming after iteration {corr.iteration} (correction "
                                   f"from {source})")

    def _load_state(self) -> bool:
        """Adopt the persisted corrections and (hybrid) the identification's data up to the
        newest of them; True if the identification was restored."""
        if self.state_file is None:
            return False
        try:
            msg = load_state(self.state_file, Float64MultiArray)
            if msg is not None:
                self._adopt(msg_to_correction(msg), str(self.state_file))
        except (StateFileError, CorrectionError) as e:  # a damaged file must not stop us
            self._error(f"ignoring learner.state_file: {e}", -1)
            return False
        identifier = self.learner.identifier
        if identifier is None or self.previous is None:
            return False
        path = self._identification_file
        try:
            msg = load_state(path, Float64MultiArray)
            if msg is None:
                raise StateFileError(f"{path} does not exist")
            identifier.restore(msg_to_normal_equations(msg), through=self.previous.iteration)
        except (StateFileError, ParametricError) as e:
            self._error(f"hybrid identification starts over from the next run: {e}", -1)
            return False
        self.get_logger().info(f"resuming the identification after iteration "
                               f"{identifier.iteration} ({identifier.rows} rows, from {path})")
        return True

    @property
    def _identification_file(self) -> Path:
        """Beside ``learner.state_file`` (hybrid): the identification's normal equations."""
        return self.state_file.with_name(self.state_file.name + ".identification")

    def _save_state(self, msg: Float64MultiArray) -> None:
        """Persist the newest correction ``msg`` (hybrid: the identification's data first). The
        alpha it was learned with is not needed again: no iteration is learned twice."""
        if self.state_file is None:
            return
        try:
            if self.learner.identifier is not None:  # first: a correction has its data on disk
                save_state(self._identification_file,
                           normal_equations_to_msg(self.learner.identifier.state()))
            save_state(self.state_file, msg)
        except OSError as e:
            self._error(f"cannot write learner.state_file {self.state_file}: {e}", -1)

    def _on_correction(self, msg: Float64MultiArray) -> None:
        """A correction on the wire (ours, or held by another publisher when we started)."""
        try:
            corr = msg_to_correction(msg)
        except CorrectionError:
            return  # the planner reports malformed corrections
        self._adopt(corr, "ilc/model_correction")

    def _on_trajectory(self, data: bytes) -> None:
        iteration = reference_iteration(cdr_frame_id(data), self.last_iteration)
        if self._holds_all_for(iteration):
            self._repeated_run(iteration)  # a pending run stays: the robot may still run it
            return
        if self.pending is not None:
            self.get_logger().warn(f"iteration {self.pending.iteration}: run replaced by a new "
                                   f"reference (iteration {iteration}) before it completed")
            self.pending = None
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

    def _on_joint_state_cdr(self, data: bytes) -> None:
        sample = self.js_cdr.decode(data)
        if sample is None:  # another layout (names, frame, sizes): rclpy reads it
            self._on_joint_state(deserialize_message(data, JointState))
        else:
            self._add_sample(*sample)

    def _on_joint_state(self, msg: JointState) -> None:
        if tuple(msg.name) != self.names:
            if not self._bad_names_reported:
                self._bad_names_reported = True
                self._error(f"joint_states names {list(msg.name)} do not match the model's "
                            f"{list(self.names)}; ignoring them", -1)
            return
        self._add_sample(time_to_seconds(msg.header.stamp), msg.position, msg.velocity,
                         msg.effort)

    def _add_sample(self, t: float, position, velocity, effort) -> None:
        """Buffer one joint state (stamp s; position rad, velocity rad/s, effort N m)."""
        if self.buffer and t < self.buffer[-1][0]:
            # The clock went back (a restarted simulator): what is buffered after t is stale.
            while self.buffer and self.buffer[-1][0] >= t:
                self.buffer.pop()
        self.buffer.append((t, position, velocity, effort))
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
        previous = self.previous_for(p.iteration)
        try:
            # The run is at the buffer's end: a long buffer is not scanned every run.
            rows = select_run_samples(samples_since(self.buffer, p.start - self.dt), p.start,
                                      p.ref.duration, self.post_roll, self.dt,
                                      self.learner.max_gap)
            run = assemble_run(rows, self.names, p.start, p.ref.duration)
            result = self.learner.learn(run, p.ref, previous, p.iteration)
        except (RunRejected, CorrectionError, ValueError) as e:
            self._refuse(p.iteration, str(e))
            return
        self._keep(result.correction)
        corr_msg = correction_to_msg(result.correction)
        self._save_state(corr_msg)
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
        self._publish(None if result.parametric is None else parametric_to_msg(result.parametric),
                      corr_msg)
        self.get_logger().info(f"iteration {p.iteration}: learned alpha from {d.samples_used} "
                               f"samples, |dtau| {result.dtau_norm:.3f} N m, |alpha| "
                               f"{result.alpha_norm:.3f} N m")

    def _publish(self, ident: Float64MultiArray | None, corr: Float64MultiArray) -> None:
        """Publish (hybrid: the identified parameters first, the planner re-plans on both) and
        hold them for :meth:`_repeated_run`."""
        if ident is not None:
            self.pub_ident.publish(ident)
        self.pub_corr.publish(corr)
        self._held = (ident, corr)

    def _holds_all_for(self, iteration: int) -> bool:
        """True if ``iteration`` is the newest correction's and this learner published it (and,
        hybrid, its identification): it can publish again all the planner needs for it."""
        if self._held is None or iteration != self.last_iteration:
            return False
        ident, corr = self._held
        return int(corr.layout.data_offset) == iteration and (
            self.learner.identifier is None or ident is not None)

    def _repeated_run(self, iteration: int) -> None:
        """A try of the iteration this learner last learned (a retry, or a restarted planner's
        resume, that crossed its correction in flight): not learned again. A second correction
        would differ from the one the planner planned the next iteration from (it ignores later
        ones), yet become the previous alpha of that next run. What the planner needs is
        published again instead, so the loop goes on even if it lost the first. (A try of an
        older iteration, from a planner that went back, is learned: it cannot go on else.)"""
        message = (f"iteration {iteration}: repeated run not learned: iteration {iteration} "
                   "was learned already; its correction is published again")
        self._publish(*self._held)
        self._status("warn", message, iteration)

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
        self._status("error", message, iteration)

    def _status(self, level: str, message: str, iteration: int) -> None:
        """Log ``message`` at ``level`` ("warn" or "error") and report it on /diagnostics,
        stamped with the newest joint state's time."""
        # one call site per severity: rclpy refuses a second severity from the same line
        if level == "error":
            self.get_logger().error(message)
        else:
            self.get_logger().warn(message)
        stamp = self.buffer[-1][0] if self.buffer else 0.0
        self.pub_diag.publish(diagnostic_msg(stamp, LEARNER_STATUS, self.robot.name,
                                             level, message, {ITERATION_KEY: iteration}))


def main(args: list[str] | None = None) -> None:
    # The events executor: the learner wakes for every batch of joint states, and rclpy's
    # Python executor rebuilt its wait set each time (ilc_ros_common.node_main).
    raise SystemExit(run_node(LearnerNode, args, events_executor=True))


if __name__ == "__main__":
    main()
