"""The simulator's protocol as a pure class: when runs start, how time advances, what goes out.

No ROS: :class:`SimProtocol` takes events (a reference, a model correction's iteration, a timer
tick with the wall time) and answers with the actions of :mod:`robot_sim.sim_actions`
(joint states, /clock, reports, state to persist, log lines, timer periods) that the node
(:mod:`robot_sim.sim_node`) carries out in order. It owns the plant
(:class:`robot_sim.plant.MujocoPlant`) and its joint_states sensing.

Rules:

* **References.** Each is validated (joint names and order, sizes, finite values, strictly
  increasing time_from_start, last point at rest, positions in the limits, duration at most
  ``sim.max_duration``, start time not in the past; on a position command interface no effort
  field, with the JTC's error :data:`robot_sim.plant.EFFORT_FIELD_ERROR`); a rejected one is
  logged and reported (level ERROR), not executed. A new reference preempts a running one (a WARN
  report), as in the JTC, and replaces one waiting for its start; with physical runs one that
  comes while the running one holds its last point (its ``sim.settle_time``) ends that one there,
  done.
* **Physical runs** (``teleport`` false, ``sim.teleport_to_start: false``): the plant is never
  reset. A reference is executed from the plant's current state from the next tick on, as the
  JTC does: up to its ``header.stamp`` (0: the next update) plus its first point's
  time_from_start the controller follows the segment from the measured state to the first point
  (:meth:`robot_sim.plant.MujocoPlant.start`), then the reference, then its last point for
  ``sim.settle_time``. Until its first motion the plant rests at the pose it starts at (held by
  its brakes: not simulated; the first motion starts at its stamp); after it the plant is
  simulated all the time, between motions with the controller holding the last point of the last
  reference: one joint state per idle tick, the measured state before its last step.
* **Teleported runs** (``teleport`` true): a run starts at the reference's ``header.stamp`` (0:
  now) with the plant reset to the reference's first point at rest; between runs the plant is
  frozen at its last pose.
* **Runs.** The noise of a run is seeded ``sim.seed + iteration``; every controller sample of the
  reference and ``sim.settle_time`` after it (with physical runs also the ones before its start)
  is simulated and, as the sensing (:mod:`robot_sim.sensing`) publishes it, sent stamped start +
  its time in whole nanoseconds, in the order and units a driver uses
  (:mod:`robot_sim.joint_states_layout`). Its report (``robot_sim: run``; an approach move's:
  ``robot_sim: approach``) follows its last sample: ERROR if the protective stop ended it. A run
  whose simulation fails is reported (ERROR) and dropped; the simulator goes on (a diverged plant
  is put back at rest at the pose it held).
* **Idle.** Sim time advances in idle ticks of ``1/sim.idle_rate_hz`` s, one joint state each.
  With ``sim.wait_for_subscribers`` > 0 the clock starts only once that many subscribers listen
  to joint_states.
* **Pacing.** With ``sim.realtime_factor`` > 0 runs go at that multiple of real time and idle
  ticks at real time. Unpaced (0) runs go ``sim.max_steps_per_tick`` controller steps per tick,
  and once a teleported reference waits for its start the idle ticks up to it go out at once
  (that many per tick): sim time jumps to the start; with nothing waiting the idle ticks keep
  wall-clock pace.
* **Clock.** ``/clock`` at ``sim.clock_rate_hz`` of sim time, plus every run's last sample, but at
  most one per ``1/sim.clock_wall_rate_hz`` s of wall time (0: no limit), each before the joint
  state of its sample.
* **Timer.** Every 2 ms while a run goes or waits to start, else once per idle tick.
* **State.** With ``keeps_state`` (``sim.state_file``) the sim time is persisted at each run start
  (as the run's end time) and every 0.5 s of wall time while idle; resumed from it, a reference
  that started before the resumed clock and arrives before anything ran (a held reference of a
  run that ran before the restart) is ignored, not run twice.

Times: ``wall`` is monotonic wall time, s; sim times are s; stamps in actions are ns.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from ilc_ros_common.diagnostics_contract import (
    APPROACH_STATUS,
    END_TIME_KEY,
    ITERATION_KEY,
    SAMPLES_KEY,
    SIM_STATUS,
    START_TIME_KEY,
)
from robot_path.params import ParamsError, ParamSpec, get
from robot_path.reference import JointReference, ReferenceError, validate_reference
from robot_path.run_metrics import run_metrics
from robot_path.stamps import to_ns

from robot_sim.joint_states_layout import JointStatesLayout
from robot_sim.plant import Execution, MujocoPlant, PlantError
from robot_sim.sensing import Sensing, SensorStream
from robot_sim.sim_actions import Action, Clock, JointStates, Log, Persist, RunReport, SetTimer
from robot_sim.sim_params import run_seed, settle_time, teleport_to_start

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
#: Timer period while a run goes or waits to start, s (steady time).
RUN_TICK_S = 0.002
#: Wall time between state saves while idle, s.
STATE_SAVE_PERIOD_S = 0.5


@dataclass(frozen=True)
class SimConfig:
    """The protocol's settings (see the module docstring); times s, rates as periods s."""

    realtime_factor: float = 0.0
    idle_dt: float = 0.02  #: idle tick, s (1 / sim.idle_rate_hz)
    max_steps: int = 200
    max_duration: float = 600.0
    min_subscribers: int = 0
    clock_dt: float = 0.01  #: sim time between /clock messages, s
    clock_wall_dt: float = 0.005  #: wall time between /clock messages at least, s (0: no limit)
    settle_time: float = 0.2
    seed: int = 0  #: noise seed of iteration 0 (run k: seed + k)
    keeps_state: bool = False  #: the sim time is persisted and was resumed from there
    teleport: bool = True  #: each run resets the plant to its first point (sim.teleport_to_start)

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> SimConfig:
        """The settings of the ``sim.*`` parameters (raises ParamsError naming a bad one)."""
        spec = {s.name: s for s in NODE_PARAMS}

        def value(name: str) -> Any:
            return get(params, spec[name])

        def rate(name: str, zero_ok: bool = False) -> float:
            v = float(value(name))
            if not (math.isfinite(v) and (v >= 0.0 if zero_ok else v > 0.0)):
                raise ParamsError(f"{name} must be {'>=' if zero_ok else '>'} 0, got {v:g}")
            return v

        max_steps = int(value("sim.max_steps_per_tick"))
        if max_steps < 1:  # 0 would stall an unpaced run
            raise ParamsError(f"sim.max_steps_per_tick must be >= 1, got {max_steps}")
        wall_rate = rate("sim.clock_wall_rate_hz", zero_ok=True)
        return cls(realtime_factor=rate("sim.realtime_factor", zero_ok=True),
                   idle_dt=1.0 / rate("sim.idle_rate_hz"), max_steps=max_steps,
                   max_duration=float(value("sim.max_duration")),
                   min_subscribers=int(value("sim.wait_for_subscribers")),
                   clock_dt=1.0 / rate("sim.clock_rate_hz"),
                   clock_wall_dt=1.0 / wall_rate if wall_rate > 0 else 0.0,
                   settle_time=settle_time(params), seed=run_seed(params, 0),
                   keeps_state=bool(value("sim.state_file")),
                   teleport=teleport_to_start(params))


class SimProtocol:
    """The rules of the module docstring for ``plant``; ``sensing`` its joint_states effects,
    ``q_hold`` the pose (rad) the plant starts at rest at (published before the first run),
    ``sim_time`` the time (s) it starts from (a resumed one with ``config.keeps_state``);
    ``layout`` the published joint names, order and effort unit (None: the model's, N m)."""

    def __init__(self, plant: MujocoPlant, config: SimConfig, sensing: Sensing,
                 q_hold: np.ndarray, sim_time: float = 0.0,
                 layout: JointStatesLayout | None = None) -> None:
        self.plant = plant
        self.config = config
        self.sensing = sensing
        self.layout = layout if layout is not None else JointStatesLayout(plant.joint_names)
        self.sim_time = float(sim_time)
        self.runs = 0  #: runs ended (done, preempted, aborted)
        self.iteration = 0  #: of the run in progress (or the last one)
        self.pending: tuple[JointReference, float] | None = None  #: (reference, start s)
        self.pending_iteration = 0
        self.pending_approach = False
        self.approach = False  #: the run in progress (or the last one) is an approach move
        self.execution: Execution | None = None
        self.stream: SensorStream | None = None
        self.run_start = 0.0
        self.clock_started = config.min_subscribers <= 0
        self.timer_period_s = RUN_TICK_S  #: the timer period asked for last, s (the first one)
        self._q_hold = np.array(q_hold, dtype=float)
        self._effort_hold = np.zeros(plant.dof)
        #: physical runs: the controller's hold (pose rad, feed-forward N m or None)
        self._hold: tuple[np.ndarray, np.ndarray | None] = (self._q_hold.copy(), None)
        self._moved = False  #: physical runs: a motion started (the brakes are off)
        if not config.teleport:
            plant.reset(self._q_hold)
        self._next_clock = 0.0  # sim s
        self._next_clock_wall = 0.0  # wall s
        self._last_idle_wall: float | None = None
        self._last_run_wall = 0.0
        self._last_save_wall = -math.inf

    @property
    def running(self) -> bool:
        """True while a run executes."""
        return self.execution is not None

    @property
    def max_run_samples(self) -> int:
        """Controller samples of the longest run accepted."""
        return math.ceil((self.config.max_duration + self.config.settle_time) / self.plant.dt) + 1

    # -- events ------------------------------------------------------------------------------
    @property
    def joint_state_names(self) -> tuple[str, ...]:
        """The joint names of the published joint_states, in their order."""
        return self.layout.names

    def on_reference(self, reference: JointReference, stamp_s: float, iteration: int,
                     approach: bool = False) -> list[Action]:
        """A reference for ``iteration`` (``approach``: the approach move before that run), to
        start at sim time ``stamp_s`` s (0: now)."""
        now = self.sim_time + (self.plant.dt if self._moved else 0.0)  # the next update
        start = now if stamp_s == 0.0 else float(stamp_s)
        try:
            validate_reference(reference, self.plant.joint_names, self.plant.limits)
            self.plant.check_interface(reference)
            if start < self.sim_time - 1e-6 and self.config.keeps_state and self.runs == 0 \
                    and self.execution is None and self.pending is None:
                return [Log("warn", f"ignoring a reference (iteration {iteration}) that started "
                                    f"at {start:.3f} s, before the resumed clock "
                                    f"{self.sim_time:.3f} s")]
            if start < self.sim_time - 1e-6:
                raise ReferenceError(f"start time {start:.3f} s is in the past (sim time "
                                     f"{self.sim_time:.3f} s)")
            if not self.config.teleport and start - now > self.config.max_duration:
                raise ReferenceError(f"start time {start:.3f} s is {start - now:.3f} s ahead, "
                                     f"more than sim.max_duration {self.config.max_duration:g} s "
                                     f"(the controller follows it from now on)")
            if reference.duration > self.config.max_duration:
                raise ReferenceError(f"duration {reference.duration:.6g} s exceeds "
                                     f"sim.max_duration {self.config.max_duration:g} s")
        except ReferenceError as e:
            return self.on_bad_reference(str(e), iteration)
        out: list[Action] = []
        ex = self.execution
        if ex is not None and not self.config.teleport and ex.k > 0 \
                and ex.t[ex.k - 1] >= ex.reference.duration - 1e-9:
            self._finish_run(ex, self._last_run_wall, out)  # it holds its last point: done
        elif ex is not None:
            out += self._report("warn", f"run {self.runs} preempted by a new trajectory",
                                {"run": self.runs, ITERATION_KEY: self.iteration})
            self._keep_hold(ex)
            self.execution = None
            self.runs += 1
        self.pending = (reference, start)
        self.pending_iteration = iteration
        self.pending_approach = bool(approach)
        out += self._set_timer(RUN_TICK_S)  # it starts (or its idle ticks go) on the next tick
        out.append(Log("info", f"accepted trajectory: {reference.t.size} points, "
                               f"{reference.duration:.3f} s, start at {start:.3f} s"))
        return out

    def on_approach(self, reference: JointReference, stamp_s: float, iteration: int
                    ) -> list[Action]:
        """The approach move before run ``iteration``: :meth:`on_reference` of one."""
        return self.on_reference(reference, stamp_s, iteration, approach=True)

    def on_bad_reference(self, reason: str, iteration: int) -> list[Action]:
        """A reference for ``iteration`` that could not be read (``reason``): rejected."""
        return self._report("error", f"rejected trajectory: {reason}",
                            {"run": self.runs, ITERATION_KEY: iteration})

    def on_tick(self, wall: float, subscribers: int = 0) -> list[Action]:
        """A timer tick at wall time ``wall`` s; ``subscribers``: joint_states subscribers now
        (read only while :attr:`clock_started` is False)."""
        out: list[Action] = []
        try:
            if self.execution is not None:
                self._advance_run(wall, out)
            else:
                self._idle(wall, subscribers, out)
        except Exception as e:  # a failed run must not take the simulator (the clock) down
            why = str(e) if isinstance(e, PlantError) else f"{type(e).__name__}: {e}"
            out += self._report("error", f"run {self.runs} aborted: {why}",
                                {"run": self.runs, ITERATION_KEY: self.iteration})
            self.execution = None
            self.pending = None
            self.runs += 1
            if not self.config.teleport:  # no state to go on from: at rest where it held
                self.plant.reset(self._hold[0])
        busy = self.execution is not None or self.pending is not None
        out += self._set_timer(RUN_TICK_S if busy else self.config.idle_dt)
        return out

    # -- rules -------------------------------------------------------------------------------
    def _samples(self, out: list[Action], stamps_ns: np.ndarray, q: np.ndarray, qd: np.ndarray,
                 effort: np.ndarray, clocks: list[tuple[int, float]]) -> None:
        """Append the joint states of rows ``stamps_ns``... (model order, N m) as published
        (:attr:`layout`), with ``Clock(t)`` before row ``i`` for each ``(i, t)`` of ``clocks``."""
        q, qd, effort = self.layout.arrange(q, qd, effort)
        _batches(out, (stamps_ns, q, qd, effort), self.layout.names, clocks)

    def _set_timer(self, period_s: float) -> list[Action]:
        if period_s == self.timer_period_s:
            return []
        self.timer_period_s = period_s
        return [SetTimer(period_s)]

    def _report(self, level: str, message: str, values: dict[str, Any],
                end_of_run: bool = False, name: str = SIM_STATUS) -> list[Action]:
        # a warning or an error is logged as it is reported (the node's Reporter)
        return [RunReport(level, message, values, self.sim_time, name=name, end_of_run=end_of_run)]

    def _clock_due(self, t: float, wall: float) -> bool:
        return t >= self._next_clock and wall >= self._next_clock_wall

    def _clock(self, t: float, wall: float) -> Clock:
        """The /clock of sim time ``t``; the next one a clock period on (in sim time, and at most
        ``clock_wall_dt`` in wall time)."""
        self._next_clock = t + self.config.clock_dt - 1e-9
        self._next_clock_wall = wall + self.config.clock_wall_dt
        return Clock(t)

    def _idle(self, wall: float, subscribers: int, out: list[Action]) -> None:
        cfg = self.config
        moving = not cfg.teleport and self._moved
        if moving and self.pending is not None and self.clock_started:
            self._start_run(wall, out)  # executed from the current state from now on
            return
        # Unpaced with a reference waiting for its start: nobody needs wall-clock pacing, so the
        # idle ticks up to the start go out at once (at most max_steps per timer tick).
        skip = cfg.realtime_factor <= 0.0 and self.pending is not None and self.clock_started
        if not skip:
            if self._last_idle_wall is None:  # the first idle tick: now
                self._last_idle_wall = wall
            elif wall - self._last_idle_wall < cfg.idle_dt:
                return
            else:
                # One idle tick per idle_dt on average (the timer wakes late by up to a period),
                # without a burst after a stall.
                self._last_idle_wall = max(self._last_idle_wall + cfg.idle_dt,
                                           wall - cfg.idle_dt)
        if not self.clock_started:
            if subscribers < cfg.min_subscribers:
                return
            self.clock_started = True
            out.append(Log("info", f"{subscribers} joint_states subscriber(s): clock started"))
        if moving:
            self._hold_tick(wall, out)
            return
        held: list[float] = []  # sim times of the held joint states
        clocks: list[tuple[int, float]] = []  # (held state it precedes, sim time)
        start = False
        for _ in range(cfg.max_steps if skip else 1):
            step = cfg.idle_dt
            if self.pending is not None:
                step = max(0.0, min(step, self.pending[1] - self.sim_time))
            self.sim_time += step
            if self.pending is not None and self.sim_time >= self.pending[1] - 1e-9:
                start = True  # the run's first sample is the state at its start time
                break
            if cfg.keeps_state and wall - self._last_save_wall >= STATE_SAVE_PERIOD_S:
                self._last_save_wall = wall
                out.append(Persist(self.sim_time))
            if self._clock_due(self.sim_time, wall):
                clocks.append((len(held), self._clock(self.sim_time, wall).t))
            held.append(self.sim_time)
        k = len(held)
        self._samples(out, to_ns(np.array(held)),
                      np.broadcast_to(self._q_hold, (k, self.plant.dof)),
                      np.zeros((k, self.plant.dof)),
                      np.broadcast_to(self._effort_hold, (k, self.plant.dof)), clocks)
        if start:
            self._start_run(wall, out)

    def _hold_tick(self, wall: float, out: list[Action]) -> None:
        """One idle tick of physical runs: the controller holds its pose for the tick's
        controller periods; the measured state after them goes out."""
        steps = max(1, round(self.config.idle_dt / self.plant.dt))
        ex = self.plant.hold(*self._hold, steps)
        ex.advance()
        self.sim_time += steps * self.plant.dt
        _, q, qd, tau = ex.measured(ex.k - 1)
        clocks = [(0, self._clock(self.sim_time, wall).t)] \
            if self._clock_due(self.sim_time, wall) else []
        # the sample of the tick's last step (the plant is one step on, as after a run)
        self._samples(out, to_ns(np.array([self.sim_time])), q[None, :], qd[None, :],
                      tau[None, :], clocks)

    def _keep_hold(self, ex: Execution) -> None:
        """What the controller holds after ``ex``: its last reference sample (pose and
        feed-forward)."""
        last = max(0, min(ex.k, ex.n_samples) - 1)
        ff = ex.reference.effort is not None and self.plant.interface == "effort"
        self._hold = (ex.q_r[last].copy(), ex.tau_ff[last].copy() if ff else None)

    def _start_run(self, wall: float, out: list[Action]) -> None:
        reference, start = self.pending
        self.pending = None
        self.iteration = self.pending_iteration
        self.approach = self.pending_approach
        self.plant.reseed(self.config.seed + self.iteration)
        lead = 0
        if self._moved:  # from the next sample on (sim_time is the last one's): lead periods
            lead = max(0, math.floor((start - self.sim_time) / self.plant.dt + 1e-9) - 1)
        self._moved = not self.config.teleport
        self.execution = self.plant.start(reference, self.config.settle_time,
                                          teleport=self.config.teleport, lead=lead,
                                          hold_effort=self._hold[1])
        self.stream = SensorStream(self.sensing, self.plant.dt, self.execution.n_samples,
                                   self.plant.dof, self.config.seed + self.iteration, first=lead)
        self.run_start = start
        if self.config.keeps_state:
            self._last_save_wall = wall
            out.append(Persist(start + reference.duration + self.config.settle_time))
        self._last_run_wall = wall

    def _advance_run(self, wall: float, out: list[Action]) -> None:
        ex, cfg = self.execution, self.config
        if cfg.realtime_factor > 0:
            steps = int((wall - self._last_run_wall) * cfg.realtime_factor / self.plant.dt)
            if steps == 0:
                return
            self._last_run_wall += steps * self.plant.dt / cfg.realtime_factor
        else:
            steps = cfg.max_steps
        new = ex.advance(steps)
        if len(new) == 0:
            return
        t0 = self.run_start
        times = t0 + ex.t[new.start:new.stop]
        published = self.stream.published(new)
        stamps, q, qd, tau = self.stream.rows(ex, new)
        # In whole nanoseconds (robot_path.stamps): stamp - start is then exactly the sample's
        # time since the start, as the offline loop's learner gets it, whatever the start time.
        stamps_ns = to_ns(t0) + to_ns(stamps)
        clocks: list[tuple[int, float]] = []
        i = 0
        while i < times.size and wall >= self._next_clock_wall:
            i += int(np.searchsorted(times[i:], self._next_clock, "left"))  # first t >= next
            if i < times.size:
                clocks.append((i, self._clock(float(times[i]), wall).t))
                i += 1
        last = ex.n_samples - 1
        if new.stop - 1 == last and not (clocks and clocks[-1][0] == times.size - 1):
            clocks.append((times.size - 1, self._clock(float(times[-1]), wall).t))
        # a /clock goes before the joint state of its sample (if that one is published)
        at = np.searchsorted(published, np.array([c[0] for c in clocks], int) + new.start)
        self._samples(out, stamps_ns, q, qd, tau,
                      [(int(a), t) for a, (_, t) in zip(at, clocks)])
        self.sim_time = float(times[-1])
        if ex.done:
            self._finish_run(ex, wall, out)

    def _finish_run(self, ex: Execution, wall: float, out: list[Action]) -> None:
        run = ex.result()
        self._q_hold = run.q_m[-1].copy()
        self._effort_hold = run.tau_m[-1].copy()
        self._keep_hold(ex)
        metrics = run_metrics(run, ex.reference, self.plant.limits.effort)
        values = {"run": self.runs, ITERATION_KEY: self.iteration, START_TIME_KEY: self.run_start,
                  SAMPLES_KEY: run.t.size, **metrics, END_TIME_KEY: self.sim_time}
        what = "approach move" if self.approach else "run"
        name = APPROACH_STATUS if self.approach else SIM_STATUS
        if ex.aborted:
            out += self._report("error", f"{what} {self.runs} aborted: {ex.abort_reason}",
                                {**values, "aborted": 1}, end_of_run=True, name=name)
        else:
            out += self._report("ok", f"{what} {self.runs} done", values, end_of_run=True,
                                name=name)
        out.append(Log("info", f"{what} {self.runs} (iteration {self.iteration}) done: "
                               f"{run.t.size} samples, rms error "
                               f"{metrics['rms_tracking_error_rad']:.2e} rad, max torque ratio "
                               f"{metrics['max_torque_ratio']:.3f}"))
        self.execution = None
        self.runs += 1
        self._last_idle_wall = wall



def _batches(out: list[Action], rows: tuple[np.ndarray, ...], names: tuple[str, ...],
             clocks: list[tuple[int, float]]) -> None:
    """Append the joint states of ``rows`` (stamps ns, position, velocity, effort), with
    ``Clock(t)`` before row ``i`` for each ``(i, t)`` of ``clocks`` (in order)."""
    stamps_ns, q, qd, effort = rows
    a = 0
    for i, t in clocks:
        if i > a:
            out.append(JointStates(stamps_ns[a:i], q[a:i], qd[a:i], effort[a:i], names))
            a = i
        out.append(Clock(t))
    if a < len(stamps_ns):
        out.append(JointStates(stamps_ns[a:], q[a:], qd[a:], effort[a:], names))
