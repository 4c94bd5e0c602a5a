"""ROS 2 node ``robot_sim``: the MuJoCo true plant under a JTC-style joint controller.

Publishes ``/clock`` (the simulation is the time source: run the other nodes with
``use_sim_time:=true``; this node steps on the steady clock either way) at ``sim.clock_rate_hz``
of sim time, independent of the joint-state rate, plus the last sample of every run, but at most
``sim.clock_wall_rate_hz`` per wall second (an unpaced run goes 20x real time and more: every
sim-time node wakes per /clock message, and sim time then advances in larger steps), and
``joint_states`` (position rad, velocity rad/s, effort = measured torque N m) while a reference
runs, as a real joint_state_broadcaster would (``robot_sim.sensing``: ``sim.joint_states_rate_hz``,
stamp jitter, drops, torque delay, scale error, bias, encoder resolution; all off by default:
every controller sample, exact, stamped with its sim time). Both go out as CDR bytes written
from a template with numpy (:mod:`ilc_ros_common.joint_state_cdr`), a tick's samples at once, and
the joint-state writer keeps up to a whole run for readers that lag. A run ended by the
protective stop (``controller.max_following_error``) is reported at level ERROR on
``/diagnostics``.
Subscribes ``joint_trajectory_controller/joint_trajectory``; every reference is validated (joint
names and order, sizes, finite values, strictly increasing time_from_start, last point at rest,
positions in the limits, start time not in the past); a rejected one is logged, reported on
``/diagnostics`` and not executed. A new reference preempts a running one, as in the JTC.

Each run resets the plant to the reference's first point at rest and starts at ``header.stamp``
(zero: now). Between runs the plant is frozen at its last pose and the clock advances in
``sim.idle_rate_hz`` ticks of 1/idle_rate s (a held joint state each). With
``sim.wait_for_subscribers`` > 0 the clock (and joint_states) only start once that many
subscribers listen to joint_states, so that no consumer misses the first run because DDS
discovery was slow.

Pacing: with ``sim.realtime_factor`` > 0, runs go at that multiple of real time and idle ticks
at real time, as on a robot. Unpaced (0), runs go as fast as the machine allows, and once a
reference is waiting for its start time the idle ticks up to it are published at once (sim time
jumps to the start instead of waiting on the wall clock); with nothing to wait for (the learner
and planner at work) the idle ticks stay at wall-clock pace.

Each run's report (``robot_sim: run`` on ``/diagnostics``) carries its wall-time figures (s):
``wall_step_s`` (MuJoCo + controller), ``wall_publish_s`` (building the joint states and clock
and handing them to the publish thread, plus the wait for it after the last step: the writes
themselves overlap the stepping), ``wall_setup_s`` (reference conversion, validation and the
run's precomputation), ``wall_run_s`` (start to last sample) and ``wall_wait_s`` (reference
accepted to start); and ``end_time_s``, the stamp of its last sample.

Faults (docs/faults.md): references are taken from transient-local and volatile publishers
alike; a run's iteration (diagnostics ``iteration``, noise seed ``sim.seed + iteration``) is the
reference's ``header.frame_id`` tag, else one more than the newest model correction seen
(:mod:`ilc_ros_common.run_identity`). With ``sim.state_file`` the simulated time is kept in that
file (at each run start as the run's end time, and every 0.5 s wall while idle), so a restarted
simulator continues its clock instead of going back to 0, and a reference held for late joiners
whose start has passed is ignored (not run twice).
"""

from __future__ import annotations

import copy
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.cdr_header import cdr_frame_id
from ilc_ros_common.conversions import (
    diagnostic_msg,
    msg_to_correction,
    seconds_to_time,
    time_to_seconds,
)
from ilc_ros_common.diagnostics_contract import (
    END_TIME_KEY,
    ITERATION_KEY,
    SAMPLES_KEY,
    SIM_STATUS,
    START_TIME_KEY,
    WALL_PUBLISH_KEY,
    WALL_PUBLISH_THREAD_KEY,
    WALL_RUN_KEY,
    WALL_SETUP_KEY,
    WALL_STEP_KEY,
    WALL_WAIT_KEY,
)
from ilc_ros_common.joint_state_cdr import JointStateCdr, clock_cdr
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.publish_thread import PublishThread
from ilc_ros_common.run_identity import reference_iteration
from ilc_ros_common.state_file import StateFileError, load_state, save_state
from ilc_ros_common.topics import (
    CLOCK_TOPIC,
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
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
    path_from_params,
    robot_from_params,
)
from robot_path.path_correction import CorrectionError
from robot_path.reference import ReferenceError, validate_reference
from robot_path.run_metrics import run_metrics
from robot_path.stamps import to_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from robot_sim.plant import Execution, PlantError
from robot_sim.sensing import SensorStream
from robot_sim.sim_params import (
    SIM_PARAMS,
    check_sensing,
    plant_from_params,
    run_seed,
    sensor_stream,
    settle_time,
)

NODE_PARAMS = (
    ParamSpec("sim.realtime_factor", 0.0,
              "pace runs at this multiple of real time (0: as fast as possible)"),
    ParamSpec("sim.idle_rate_hz", 50.0, "clock/joint-state rate while idle, Hz (wall and sim)"),
    ParamSpec("sim.max_steps_per_tick", 200,
              "controller steps (and skipped idle ticks) per timer tick when unpaced"),
    ParamSpec("sim.max_duration", 600.0,
              "longest reference accepted, s (its samples are precomputed in memory)"),
    ParamSpec("sim.wait_for_subscribers", 0,
              "joint_states subscribers needed before the clock starts (0: start at once)"),
    ParamSpec("sim.clock_rate_hz", 100.0,
              "/clock rate in sim time, Hz, independent of joint_states (plus each run's end)"),
    ParamSpec("sim.clock_wall_rate_hz", 200.0,
              "most /clock messages per wall second, Hz (0: no limit; binds above real time)"),
    ParamSpec("sim.state_file", "",
              "file the simulated time is kept in and resumed from ('' = start at 0)"),
)
STATE_SAVE_PERIOD_S = 0.5
TICK_S = 0.002
#: Timer wakes per idle tick while nothing runs or waits to start: one. Every executor wake-up
#: costs 0.3-0.7 ms of CPU here (docs/performance.md), on the cores the learner and the planner
#: work on: 2 ms ticks made 500 a second, two per idle tick 100 (124-146 ms of CPU a second).
IDLE_WAKES = 1
#: Joint states and /clock messages queued for the publish thread at most (about 0.8 MB, ten
#: ticks of sim.max_steps_per_tick = 200 samples): more than a default-scenario run writes.
PUBLISH_BACKLOG = 2000


class SimNode(Node):
    """Thin adapter around :class:`robot_sim.plant.MujocoPlant`."""

    def __init__(self, **node_kwargs: Any) -> None:
        """``node_kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``,
        ``parameter_overrides``), for running the node in-process."""
        super().__init__("robot_sim", **node_kwargs)
        self.params: dict[str, Any] = declare_specs(self, ROBOT_PATH_PARAMS, SIM_PARAMS,
                                                    NODE_PARAMS)
        self.robot = robot_from_params(self.params)
        self.path = path_from_params(self.params, self.robot)
        self.plant = plant_from_params(self.params, self.robot)
        check_sensing(self.params, self.plant.dt, self.robot.dof)  # bad settings fail here
        self.stream: SensorStream | None = None
        self.settle = settle_time(self.params)
        self.max_duration = float(self.params["sim.max_duration"])
        self.rt_factor = float(self.params["sim.realtime_factor"])
        idle_rate = float(self.params["sim.idle_rate_hz"])
        if not (np.isfinite(idle_rate) and idle_rate > 0.0):
            raise ParamsError(f"sim.idle_rate_hz must be > 0, got {idle_rate:g}")
        self.idle_dt = 1.0 / idle_rate
        self.max_steps = int(self.params["sim.max_steps_per_tick"])
        if self.max_steps < 1:  # 0 would stall an unpaced run
            raise ParamsError(f"sim.max_steps_per_tick must be >= 1, got {self.max_steps}")
        self.min_subscribers = int(self.params["sim.wait_for_subscribers"])
        clock_rate = float(self.params["sim.clock_rate_hz"])
        if not clock_rate > 0.0:
            raise ParamsError(f"sim.clock_rate_hz must be > 0, got {clock_rate:g}")
        self.clock_dt = 1.0 / clock_rate
        wall_rate = float(self.params["sim.clock_wall_rate_hz"])
        if not wall_rate >= 0.0:
            raise ParamsError(f"sim.clock_wall_rate_hz must be >= 0, got {wall_rate:g}")
        self.clock_wall_dt = 1.0 / wall_rate if wall_rate > 0 else 0.0
        self._next_clock = 0.0
        self._next_clock_wall = 0.0  # monotonic s
        self._wall = {"step": 0.0, "publish": 0.0, "accepted": 0.0, "start": 0.0, "setup": 0.0,
                      "thread": 0.0}
        self.clock_started = self.min_subscribers <= 0
        self.names = self.robot.joint_names
        # Joint states and /clock go out as CDR bytes written with numpy, a tick's samples at
        # once (ilc_ros_common.joint_state_cdr): one rclpy message object per sample cost more
        # than the DDS write itself.
        self.js_cdr = JointStateCdr(self.names)
        self.sim_time = 0.0
        self.q_hold = self.path.q(0.0)
        self.effort_hold = np.zeros(self.robot.dof)
        self.runs = 0
        self.iteration = 0  # of the run in progress
        self.pending_iteration = 0
        self.last_correction: int | None = None
        self.state_file = Path(self.params["sim.state_file"]) if \
            self.params["sim.state_file"] else None
        self._last_save_wall = 0.0
        self.sim_time = self._load_state()
        self.pending: tuple[Any, float] | None = None
        self.execution: Execution | None = None
        self.run_start = 0.0
        self._last_idle_wall = time.monotonic()
        self._last_run_wall = time.monotonic()
        self.pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, 10)
        # The writer keeps a whole run: a sample lost on the way (a full transport queue while
        # the unpaced simulator publishes tens of thousands per second) is repaired from the
        # writer's history after the next heartbeat (up to 3 s by default); with 20,000 kept, a
        # 60 s run lost samples for good.
        js_qos = copy.copy(JOINT_STATES_QOS)
        js_qos.depth = max(JOINT_STATES_QOS.depth,
                           math.ceil((self.max_duration + self.settle) / self.plant.dt) + 1)
        self.pub_js = self.create_publisher(JointState, JOINT_STATES_TOPIC, js_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        # A run's joint states and /clock are written by a thread of their own while the next
        # steps are computed (ilc_ros_common.publish_thread), in order; idle ticks publish in
        # line once it has drained. At most PUBLISH_BACKLOG items wait: the stepping does not
        # run far ahead of the writes in a long run (memory).
        self.out = PublishThread("robot_sim-publish", max_pending=PUBLISH_BACKLOG)
        # Raw: the reference is read from its CDR bytes with numpy (ilc_ros_common.trajectory_cdr).
        create_open_subscription(self, JointTrajectory, TRAJECTORY_TOPIC, self._on_trajectory,
                                 TRAJECTORY_QOS, raw=True)
        self.create_subscription(Float64MultiArray, CORRECTION_TOPIC, self._on_correction,
                                 CORRECTION_QOS)
        # The simulator is the time source: its stepping timer runs on the steady clock, so
        # use_sim_time (set for every node by the launch files) cannot stall it.
        self._timer = self.create_timer(TICK_S, self._tick,
                                        clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"simulator ready: robot '{self.robot.name}' ({self.robot.dof} joints), "
            f"controller {1.0 / self.plant.dt:.0f} Hz, realtime factor {self.rt_factor:g}")

    # -- state -------------------------------------------------------------------------------
    def _load_state(self) -> float:
        """Simulated time to start from, s (``sim.state_file``, else 0)."""
        if self.state_file is None:
            return 0.0
        try:
            msg = load_state(self.state_file, Clock)
        except StateFileError as e:
            self.get_logger().error(f"ignoring sim.state_file: {e}")
            return 0.0
        if msg is None:
            return 0.0
        t = time_to_seconds(msg.clock)
        self.get_logger().info(f"resuming the clock at {t:.3f} s ({self.state_file})")
        return t

    def _save_state(self, sim_time: float) -> None:
        if self.state_file is None:
            return
        self._last_save_wall = time.monotonic()
        try:
            save_state(self.state_file, Clock(clock=seconds_to_time(sim_time)))
        except OSError as e:
            self.get_logger().error(f"cannot write sim.state_file {self.state_file}: {e}")

    def _on_correction(self, msg: Float64MultiArray) -> None:
        try:
            k = msg_to_correction(msg).iteration
        except CorrectionError:
            return
        self.last_correction = k if self.last_correction is None else max(k, self.last_correction)

    # -- references --------------------------------------------------------------------------
    def _on_trajectory(self, data: bytes) -> None:
        w0 = time.perf_counter()
        iteration = reference_iteration(cdr_frame_id(data), self.last_correction)
        try:
            ref, stamp = cdr_to_reference(data)
            validate_reference(ref, self.names, self.robot.limits)
            start = self.sim_time if stamp == 0.0 else stamp
            if start < self.sim_time - 1e-6 and self.state_file is not None and \
                    self.runs == 0 and self.execution is None and self.pending is None:
                # The held reference of a run that ran before this simulator restarted.
                self.get_logger().warn(f"ignoring a reference (iteration {iteration}) that "
                                       f"started at {start:.3f} s, before the resumed clock "
                                       f"{self.sim_time:.3f} s")
                return
            if start < self.sim_time - 1e-6:
                raise ReferenceError(f"start time {start:.3f} s is in the past (sim time "
                                     f"{self.sim_time:.3f} s)")
            if ref.duration > self.max_duration:
                raise ReferenceError(f"duration {ref.duration:.6g} s exceeds sim.max_duration "
                                     f"{self.max_duration:g} s")
        except ReferenceError as e:
            self._report("error", f"rejected trajectory: {e}", {"run": self.runs,
                                                                  ITERATION_KEY: iteration})
            return
        if self.execution is not None:
            self._report("warn", f"run {self.runs} preempted by a new trajectory",
                         {"run": self.runs, ITERATION_KEY: self.iteration})
            self.execution = None
            self.runs += 1
        self.pending = (ref, start)
        self.pending_iteration = iteration
        self._set_tick(TICK_S)  # it starts (or its idle ticks go) on the next 2 ms tick
        self._wall["accepted"] = time.perf_counter()
        self._wall["setup"] = self._wall["accepted"] - w0
        self.get_logger().info(f"accepted trajectory: {ref.t.size} points, {ref.duration:.3f} s, "
                               f"start at {start:.3f} s")

    # -- time stepping -----------------------------------------------------------------------
    def _tick(self) -> None:
        try:
            if self.execution is not None:
                self._advance_run()
            else:
                self._idle()
        except Exception as e:  # a failed run must not take the simulator (the clock) down
            why = str(e) if isinstance(e, PlantError) else f"{type(e).__name__}: {e}"
            self._report("error", f"run {self.runs} aborted: {why}",
                         {"run": self.runs, ITERATION_KEY: self.iteration})
            self.execution = None
            self.pending = None
            self.runs += 1
        busy = self.execution is not None or self.pending is not None
        self._set_tick(TICK_S if busy else self.idle_dt / IDLE_WAKES)

    def _set_tick(self, period_s: float) -> None:
        """Tick every ``period_s`` s of steady time from now on (no-op if it does already)."""
        ns = round(period_s * 1e9)
        if self._timer.timer_period_ns != ns:
            self._timer.timer_period_ns = ns
            self._timer.reset()

    def _idle(self) -> None:
        if self.out.pending:  # a run ended (done, preempted, aborted): its samples go first
            self._drain()
        # Unpaced with a reference waiting for its start: nobody needs wall-clock pacing, so the
        # idle ticks up to the start go out at once (at most max_steps per timer tick).
        skip = self.rt_factor <= 0.0 and self.pending is not None and self.clock_started
        if not skip:
            now = time.monotonic()
            if now - self._last_idle_wall < self.idle_dt:
                return
            # One idle tick per idle_dt on average (the timer wakes late by up to a period),
            # without a burst after a stall.
            self._last_idle_wall = max(self._last_idle_wall + self.idle_dt, now - self.idle_dt)
        if not self.clock_started:
            if self.pub_js.get_subscription_count() < self.min_subscribers:
                return
            self.clock_started = True
            self.get_logger().info(f"{self.pub_js.get_subscription_count()} joint_states "
                                   "subscriber(s): clock started")
        for _ in range(self.max_steps if skip else 1):
            if self._idle_tick():
                return

    def _idle_tick(self) -> bool:
        """Advance sim time by one idle tick (publishing the held state) or up to the pending
        start (then starting the run); True once the run started."""
        step = self.idle_dt
        if self.pending is not None:
            step = max(0.0, min(step, self.pending[1] - self.sim_time))
        self.sim_time += step
        if self.pending is not None and self.sim_time >= self.pending[1] - 1e-9:
            ref, start = self.pending
            self.pending = None
            w0 = time.perf_counter()
            self.iteration = self.pending_iteration
            self.plant.reseed(run_seed(self.params, self.iteration))
            self.execution = self.plant.start(ref, self.settle)
            self.stream = sensor_stream(self.params, self.execution, self.iteration)
            self.run_start = start
            self._save_state(start + ref.duration + self.settle)
            self._last_run_wall = time.monotonic()
            w1 = time.perf_counter()
            self._wall.update(step=0.0, publish=0.0, start=w1, thread=self.out.busy_s,
                              setup=self._wall["setup"] + w1 - w0)
            return True  # the run's first sample is the state at its start time
        if self.state_file is not None and \
                time.monotonic() - self._last_save_wall >= STATE_SAVE_PERIOD_S:
            self._save_state(self.sim_time)
        if self.sim_time >= self._next_clock and time.monotonic() >= self._next_clock_wall:
            self._publish_clock(self.sim_time)
        self.pub_js.publish(self.js_cdr.encode_one(self.sim_time, self.q_hold,
                                                   np.zeros_like(self.q_hold),
                                                   self.effort_hold))
        return False

    def _advance_run(self) -> None:
        ex = self.execution
        if self.rt_factor > 0:
            now = time.monotonic()
            steps = int((now - self._last_run_wall) * self.rt_factor / self.plant.dt)
            if steps == 0:
                return
            self._last_run_wall += steps * self.plant.dt / self.rt_factor
        else:
            steps = self.max_steps
        w0 = time.perf_counter()
        new = ex.advance(steps)
        w1 = time.perf_counter()
        self._wall["step"] += w1 - w0
        if len(new) == 0:
            return
        t0 = self.run_start
        last = ex.n_samples - 1
        published = set(self.stream.published(new).tolist())
        stamps, q, qd, tau = self.stream.rows(ex, new)
        # In whole nanoseconds (robot_path.stamps): stamp - start is then exactly the sample's
        # time since the start, as the offline loop's learner gets it, whatever the start time.
        rows = self.js_cdr.encode(to_ns(t0) + to_ns(stamps), q, qd, tau)
        row = 0
        publish_js, publish_clock = self.pub_js.publish, self.pub_clock.publish
        items = []
        for k in new:
            t = t0 + float(ex.t[k])
            if (t >= self._next_clock and time.monotonic() >= self._next_clock_wall) or k == last:
                items.append((publish_clock, self._clock_message(t)))
            if k in published:
                items.append((publish_js, rows[row].tobytes()))
                row += 1
        self.out.submit(items)
        self.sim_time = t0 + float(ex.t[new[-1]])
        self._wall["publish"] += time.perf_counter() - w1
        if ex.done:
            w2 = time.perf_counter()
            self._drain()  # the report follows the run's last sample
            self._wall["publish"] += time.perf_counter() - w2
            self._finish_run(ex)

    def _finish_run(self, ex: Execution) -> None:
        run = ex.result()
        self.q_hold = run.q_m[-1].copy()
        self.effort_hold = run.tau_m[-1].copy()
        metrics = run_metrics(run, ex.reference, self.robot.limits.effort)
        w = self._wall
        values = {"run": self.runs, ITERATION_KEY: self.iteration, START_TIME_KEY: self.run_start,
                  SAMPLES_KEY: run.t.size, **metrics, WALL_STEP_KEY: w["step"],
                  WALL_PUBLISH_KEY: w["publish"], WALL_RUN_KEY: time.perf_counter() - w["start"],
                  WALL_PUBLISH_THREAD_KEY: self.out.busy_s - w["thread"],
                  WALL_WAIT_KEY: w["start"] - w["accepted"], WALL_SETUP_KEY: w["setup"],
                  END_TIME_KEY: self.sim_time}
        if ex.aborted:
            self._report("error", f"run {self.runs} aborted: {ex.abort_reason}",
                         {**values, "aborted": 1})
        else:
            self._report("ok", f"run {self.runs} done", values)
        self.get_logger().info(
            f"run {self.runs} done: {run.t.size} samples, rms error "
            f"{metrics['rms_tracking_error_rad']:.2e} rad, max torque ratio "
            f"{metrics['max_torque_ratio']:.3f}")
        self.execution = None
        self.runs += 1
        self._last_idle_wall = time.monotonic()

    def _clock_message(self, t: float) -> bytes:
        """The /clock message of sim time ``t`` (s), scheduling the next one a clock period on
        (in sim time, and at most ``sim.clock_wall_rate_hz`` in wall time)."""
        self._next_clock = t + self.clock_dt - 1e-9
        self._next_clock_wall = time.monotonic() + self.clock_wall_dt
        return clock_cdr(t)

    def _publish_clock(self, t: float) -> None:
        """Publish sim time ``t`` (s) on /clock now (idle ticks)."""
        self.pub_clock.publish(self._clock_message(t))

    def _drain(self) -> None:
        """Wait until the publish thread has written everything submitted (a run's samples)."""
        self.out.drain()
        if self.out.error is not None:
            error, self.out.error = self.out.error, None
            self.get_logger().error(f"publishing joint_states or /clock failed: "
                                    f"{type(error).__name__}: {error}")

    def destroy_node(self) -> None:
        self.out.close()
        super().destroy_node()

    def _report(self, level: str, message: str, values: dict) -> None:
        if level == "error":
            self.get_logger().error(message)
        elif level == "warn":
            self.get_logger().warn(message)
        self.pub_diag.publish(diagnostic_msg(self.sim_time, SIM_STATUS, self.robot.name,
                                             level, message, values))


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(SimNode, args, events_executor=True))


if __name__ == "__main__":
    main()
