"""The planner node's protocol as a pure class: when to plan, publish, repeat and resume.

:class:`PlannerProtocol` takes events and answers with actions that the node
(:mod:`topt_planner.planner_node`) carries out in order; it knows no ROS, threads or files.

Events (``now``: a monotonic wall time, s):

* :meth:`~PlannerProtocol.start`: the node is up; answers :class:`Plan` of iteration 0.
* :meth:`~PlannerProtocol.correction`: one learning step (:class:`ModelCorrection`: alpha and,
  in hybrid mode, the identification of the same run) from the topic or the state file.
* :meth:`~PlannerProtocol.refuse`: a correction message that did not decode;
  :meth:`~PlannerProtocol.error`: the state file could not be read or written.
* :meth:`~PlannerProtocol.plan_finished`: the result of a :class:`Plan` (or the exception it
  raised) with its wall time.
* :meth:`~PlannerProtocol.gate`: the start timer's tick, with what the first reference still
  waits for ('' once the subscribers, the correction publisher and the clock are there).
* :meth:`~PlannerProtocol.tick`: the retry timer's tick.
* :meth:`~PlannerProtocol.joint_state`: one joint state of the arm as a driver publishes it
  (stamp s on the joint states' clock; names in its order, extra joints: the model's are
  selected by name, :class:`robot_path.joint_selection.JointSelection`; positions rad,
  velocities rad/s).
* :meth:`~PlannerProtocol.learner_refused`: the learner's ERROR report of run k.

Actions: :class:`Plan` (plan ``iteration`` from ``correction``, then report
:meth:`~PlannerProtocol.plan_finished`), :class:`Publish` (a reference as it goes out, with its
``header.frame_id`` and ``header.stamp``: a run tagged ``ilc_iteration=<k>``, or an approach move
tagged ``ilc_approach=<k>``), :class:`Report` (a ``/diagnostics`` status; a WARN or ERROR one is
logged with it), :class:`Persist` (the correction planned from, to the state file) and
:class:`Log` (a line for the log only).

Rules:

* **Start gate**: the first reference goes out once nothing is missing, then ``recovery_wait``
  s more (a held correction can arrive), and once its plan is done.
* **Resume**: a correction of iteration k >= the current one before the first reference means the
  loop ran before this planner started: it plans k + 1 from it, and that plan is the first
  reference (a failed one is reported at the gate, nothing published).
* **Re-plan**: after the first reference, the correction of the iteration last published is
  planned as the next iteration; an older one is ignored (warning), a newer one refused (error);
  one arriving while a plan runs is ignored (warning). With ``max_iterations`` K > 0 no iteration
  >= K is planned. A failed plan does not consume the iteration (its retry can still answer).
* **Checks**: a correction for other joints, non-finite or with |alpha| above the effort limits
  (:mod:`topt_planner.plan_checks`) is refused with an error report and never planned with; in
  hybrid mode one without its identification is refused too, in alpha mode an identification
  is dropped (warning). A plan that fails (the planner's own check of its reference included)
  is reported and never published.
* **Retry**: a reference whose correction has not come ``retry_timeout`` s after its expected
  end (start delay + duration) is published again (WARN report with the retry count); each
  further retry of the same iteration waits twice as long, up to 16x. The deadline is dropped
  once the correction comes (a retry during the re-plan would cross the next reference).
* **Persist**: the correction a published plan was made from is persisted before the reference
  goes out.
* **Shape**: every reference goes out with the feed-forward and the size of
  :mod:`topt_planner.outgoing_reference` (``planner.feedforward``,
  ``planner.reference_rate_hz``).
* **Start check** (physical runs, ``start_check``: ``sim.teleport_to_start`` false): a reference
  due to go out (the first, a re-plan, a retry, a repeat) waits for the first measured state at
  rest (:func:`robot_path.approach.at_rest`) stamped at or after the end of the last motion this
  planner published (any, before its first). At the path start within ``start_tolerance``
  (:func:`robot_path.approach.at_start`) the reference goes out stamped that sample's stamp +
  ``start_delay``; elsewhere an approach move from the measured position to the path start goes
  out instead (:func:`topt_planner.outgoing_reference.approach_reference` on the model the
  reference was planned with; stamped the same way, tagged ``ilc_approach=<k>``) and the check
  repeats after its end. An approach that cannot be planned or fails the check is reported
  (ERROR) and nothing goes out; after :data:`MAX_APPROACHES` approaches without arriving the run
  is not started (ERROR). Without the check (teleported runs) a reference goes out at once,
  stamped now + ``start_delay`` on the node clock (``Publish.stamp`` None).
* **Repeat**: the learner's refusal of run k, the iteration last published (no plan or check in
  flight), repeats run k (WARN report with the retry count), through the start check; after
  :data:`MAX_REFUSALS` refusals of one iteration it is no longer repeated (ERROR). A correction
  of k drops a repeat of k still waiting for its start check.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ilc_ros_common.diagnostics_contract import (
    DURATION_KEY,
    ITERATION_KEY,
    LEARNER_STATUS,
    PLAN_TIME_KEY,
    RETRY_KEY,
)
from ilc_ros_common.protocol_actions import Log, Report
from ilc_ros_common.run_identity import approach_tag, iteration_tag
from robot_path.approach import ApproachError, at_rest, at_start
from robot_path.joint_selection import JointSelection, JointSelectionError
from robot_path.model_correction import ModelCorrection
from robot_path.reference import JointReference, ReferenceError
from robot_path.robot_model import RobotModel

from topt_planner.outgoing_reference import (
    OutgoingSettings,
    approach_reference,
    outgoing_reference,
)
from topt_planner.plan_checks import model_correction_problem
from topt_planner.planner import PlanResult

#: wall time between two "waiting for" lines of the start gate, s
WAIT_LOG_S = 5.0
#: a retry waits at most this many times ``retry_timeout``
MAX_BACKOFF = 16
#: approach moves before one run at most
MAX_APPROACHES = 3
#: refusals of one iteration by the learner that are answered with a repeat
MAX_REFUSALS = 3


@dataclass(frozen=True)
class Plan:
    """Plan ``iteration`` from ``correction`` (None: alpha = 0, nominal model)."""

    iteration: int
    correction: ModelCorrection | None


@dataclass(frozen=True)
class Publish:
    """Publish ``reference`` with ``header.frame_id`` = ``frame_id`` and ``header.stamp`` =
    ``stamp`` (s on the joint states' clock; None: the node clock's now + start delay).

    ``iteration``: the run it is (or the approach leads to); ``retry``: the run again;
    ``result``: the plan (None for an approach move)."""

    iteration: int
    reference: JointReference = field(compare=False)
    frame_id: str
    stamp: float | None = None
    retry: bool = False
    result: PlanResult | None = field(default=None, compare=False)

    @property
    def approach(self) -> bool:
        """Whether this is an approach move."""
        return self.result is None


@dataclass(frozen=True)
class Persist:
    """Keep ``correction`` (the one the reference about to go out was planned from)."""

    correction: ModelCorrection


Action = Plan | Publish | Report | Persist | Log


@dataclass(frozen=True)
class ProtocolSettings:
    """The node's timing parameters (s) and limits.

    Attributes:
        start_delay: time from publishing a reference to its start, s.
        recovery_wait: wall time after the gate opens for a held correction, s.
        retry_timeout: wall time after a reference's expected end before it is repeated, s
            (0: never).
        max_iterations: iterations planned at most (0: no limit).
        hybrid: corrections carry the identification (``learner.mode: hybrid``).
        report_values: values added to every "solved" report (grid size, scenario).
        outgoing: feed-forward, size and approach scale of the references.
        start_check: physical runs: the start check and approach moves before every run.
        start_tolerance: a run starts within this of the path start, rad.
        effort_scale: N m per published effort unit of the joint states (one, or per joint).
    """

    start_delay: float = 0.5
    recovery_wait: float = 1.0
    retry_timeout: float = 10.0
    max_iterations: int = 0
    hybrid: bool = False
    report_values: dict[str, Any] = field(default_factory=dict)
    outgoing: OutgoingSettings = field(default_factory=OutgoingSettings)
    start_check: bool = False
    start_tolerance: float = 0.01
    effort_scale: tuple[float, ...] = (1.0,)


@dataclass(frozen=True)
class _Ready:
    """A plan ready to go out: its result, iteration, reference and the model it was planned
    with."""

    result: PlanResult
    iteration: int
    reference: JointReference
    model: RobotModel


@dataclass
class _Waiting:
    """A reference waiting for the start check."""

    ready: _Ready
    retry: bool
    since: float  # wall s
    approaches: int = 0


def refused_run(status: str, error: bool, values: dict[str, str]) -> int | None:
    """The run a ``/diagnostics`` status refuses: a learner ERROR (``status``
    :data:`~ilc_ros_common.diagnostics_contract.LEARNER_STATUS`) with an iteration >= 0 in
    ``values`` (None: not a refusal)."""
    k = values.get(ITERATION_KEY, "") if status == LEARNER_STATUS and error else ""
    return int(k) if k.isdigit() else None


class PlannerProtocol:
    """The rules of the module docstring for ``robot`` (the nominal model: joints and limits);
    ``model_of(correction)`` is the model a plan from ``correction`` is made with (default: the
    nominal one), for the feed-forward's gravity and the approach moves."""

    def __init__(self, robot: RobotModel, settings: ProtocolSettings,
                 model_of: Callable[[ModelCorrection | None], RobotModel] | None = None
                 ) -> None:
        self.robot = robot
        self.settings = settings
        self.model_of = model_of or (lambda corr: robot)
        #: the model's joints out of joint states (raises JointSelectionError for a bad scale)
        self.selection = JointSelection(robot.joint_names, settings.effort_scale)
        self._bad_names: set[tuple[str, ...]] = set()
        #: the last iteration planned and published (or resumed to)
        self.iteration = 0
        #: the start gate opened (the first reference went out, or waits for the start check)
        self.started = False
        self.retries = 0  #: retries published so far
        #: the correction the last published plan (or the resumed one) came from
        self.planned_from: ModelCorrection | None = None
        self._busy: Plan | None = None  # the plan in flight
        self._queued: ModelCorrection | None = None  # a resume waiting for the plan in flight
        self._first: tuple[_Ready | PlanResult, int, float] | None = None  # (plan, k, wall s)
        self._last: _Ready | None = None  # the run last published (or waiting to be)
        self._waiting: _Waiting | None = None  # a reference waiting for the start check
        self._motion_end: float | None = None  # stamp s of the end of the last motion published
        self._refusals = 0  # learner refusals of the iteration last published
        self._open = False  # the run last published still waits for its correction
        self._attempt = 0  # retries of the iteration last published
        self._deadline: float | None = None
        self._gate_open_since: float | None = None
        self._waiting_since: float | None = None
        self._waiting_logged = 0.0
        self._out: list[Action] = []

    @property
    def planning(self) -> int | None:
        """The iteration being planned (None: no plan in flight)."""
        return None if self._busy is None else self._busy.iteration

    # -- events ----------------------------------------------------------------------------------

    def start(self) -> list[Action]:
        """The node is up: plan iteration 0."""
        self._plan(Plan(0, None))
        return self._take()

    def correction(self, corr: ModelCorrection) -> list[Action]:
        """One learning step arrived (topic or state file)."""
        problem = model_correction_problem(corr, self.robot)
        if not problem and self.settings.hybrid and corr.identified is None:
            problem = f"hybrid mode needs the identified parameters of run {corr.iteration}"
        if problem:
            self._error(f"rejected model correction: {problem}", self.iteration)
            return self._take()
        if corr.identified is not None and not self.settings.hybrid:
            self._log("warn", "ignoring identified parameters: learner.mode is not hybrid")
            corr = ModelCorrection(corr.alpha)
        if not self.started:
            self._resume(corr)
        elif corr.iteration < self.iteration:
            self._log("warn", f"ignoring correction from iteration {corr.iteration}: iteration "
                              f"{self.iteration} is already planned")
        elif corr.iteration > self.iteration:
            self._error(f"rejected model correction: it is tied to iteration {corr.iteration}, "
                        f"but the last reference published is iteration {self.iteration}",
                        self.iteration)
        else:
            self._replan(corr)
        return self._take()

    def refuse(self, what: str, reason: str) -> list[Action]:
        """A message ``what`` ("model correction") that could not be decoded, because of
        ``reason``."""
        return self.error(f"rejected {what}: {reason}")

    def error(self, message: str) -> list[Action]:
        """Something the node could not do (read or write its state file): reported at the
        current iteration."""
        self._error(message, self.iteration)
        return self._take()

    def plan_finished(self, result: PlanResult | Exception, plan_time_s: float,
                      now: float) -> list[Action]:
        """The plan in flight is done: ``result`` or the exception it raised, after
        ``plan_time_s`` s."""
        plan, self._busy = self._busy, None
        if plan is None:
            raise RuntimeError("plan_finished without a plan in flight")
        k = plan.iteration
        ready = self._ready(result, plan) if isinstance(result, PlanResult) else result
        if isinstance(ready, Exception):
            self._error(f"iteration {k}: planning failed: {type(ready).__name__}: {ready}", k)
        elif not self.started:
            self._first = (ready, k, plan_time_s)
            if plan.correction is not None:  # a resume
                self._log("info", f"resuming after iteration {plan.correction.iteration}")
                if result.ok:
                    self.iteration = k
                    self._persist(plan.correction)
                else:
                    self.iteration = plan.correction.iteration
        else:
            self._report(result, k, plan_time_s)
            if result.ok:  # a failed plan does not consume the iteration: a retry can answer
                self.iteration = k
                self._persist(plan.correction)
                self._publish(ready, now)
        if self._queued is not None and not self.started:
            queued, self._queued = self._queued, None
            self._resume(queued)
        return self._take()

    def gate(self, missing: str, now: float) -> list[Action]:
        """The start timer's tick: ``missing`` is what the first reference still waits for
        ('' for nothing); publishes it once nothing was missing for ``recovery_wait`` s and its
        plan is done."""
        if self.started:
            return []
        if missing:
            self._gate_open_since = None
            self._say_waiting(missing, now)
            return self._take()
        if self._gate_open_since is None:
            self._gate_open_since = now
        if now - self._gate_open_since < self.settings.recovery_wait:
            return []
        if self._busy is not None or self._first is None:
            self._say_waiting(f"the plan of iteration {self._pending_iteration()}", now)
            return self._take()
        ready, k, plan_time = self._first
        self._first = None
        self.started = True
        self._report(ready.result if isinstance(ready, _Ready) else ready, k, plan_time)
        if isinstance(ready, _Ready):
            self._publish(ready, now)
        return self._take()

    def tick(self, now: float) -> list[Action]:
        """The retry timer's tick: publish the last reference again when its correction is
        overdue (and say what a start check still waits for)."""
        if self._waiting is not None:
            after = ("" if self._motion_end is None
                     else f" stamped from {self._motion_end:.3f} s (the last motion's end)")
            self._say_waiting(f"a joint state at rest{after}", now)
            return self._take()
        if self._deadline is None or now < self._deadline:
            return []
        self._attempt += 1
        waited = self.settings.retry_timeout * self._backoff(self._attempt - 1)
        self._repeat(f"iteration {self._last.iteration}: no model correction {waited:g} s "
                     f"after the run's expected end; publishing its reference again", now)
        return self._take()

    def joint_state(self, stamp: float, names: Sequence[str], position: Sequence[float],
                    velocity: Sequence[float], now: float) -> list[Action]:
        """A joint state as a driver publishes it (``stamp`` s; ``names`` in its order, extra
        joints ignored; positions rad, velocities rad/s): decides a waiting start check when
        it is the first at rest after the last motion's end. Joint states that lack a model
        joint are reported once per name list."""
        w = self._waiting
        if w is None or (self._motion_end is not None and stamp < self._motion_end):
            return []
        try:
            q = self.selection.select(names, position)
            qd = self.selection.select(names, velocity)
        except JointSelectionError as e:
            if tuple(names) not in self._bad_names:
                self._bad_names.add(tuple(names))
                self._error(f"ignoring joint_states: {e}", w.ready.iteration)
            return self._take()
        if not at_rest(qd):
            return []
        ready, k = w.ready, w.ready.iteration
        q_start = ready.reference.positions[0]
        ok, reason = at_start(q, qd, q_start, self.settings.start_tolerance,
                              self.robot.joint_names)
        start = stamp + self.settings.start_delay
        if ok:
            self._waiting = None
            self._send(ready, now, w.retry, start)
        elif w.approaches >= MAX_APPROACHES:
            self._waiting = None
            self._error(f"iteration {k}: the arm is not at the path start after "
                        f"{w.approaches} approach moves ({reason}); run {k} is not started", k)
        else:
            try:
                ref = approach_reference(ready.model, q, q_start,
                                         self.settings.outgoing)
            except (ApproachError, ReferenceError) as e:
                self._waiting = None
                self._error(f"iteration {k}: approach move refused: {e}", k)
                return self._take()
            w.approaches += 1
            self._motion_end = start + ref.duration
            self._emit(Publish(k, ref, approach_tag(k), start))
            self._log("info", f"iteration {k}: approach move {w.approaches} ({reason}), "
                              f"{ref.t.size} points, {ref.duration:.3f} s")
        return self._take()

    def learner_refused(self, iteration: int, message: str, now: float) -> list[Action]:
        """The learner refused run ``iteration`` (its ERROR report, ``message``): run it again
        if it is the one last published and nothing newer is under way."""
        last = self._last
        if (last is None or iteration != last.iteration or self._busy is not None
                or self._waiting is not None or not self._open):
            return []
        self._refusals += 1
        if self._refusals > MAX_REFUSALS:
            self._deadline, self._open = None, False
            self._error(f"iteration {iteration}: refused by the learner {self._refusals} times "
                        f"({message}); not repeated again", iteration)
            return self._take()
        self._repeat(f"iteration {iteration}: the learner refused the run ({message}); "
                     f"publishing its reference again", now)
        return self._take()

    # -- rules -----------------------------------------------------------------------------------

    def _pending_iteration(self) -> int:
        if self._busy is not None:
            return self._busy.iteration
        return self._first[1] if self._first is not None else self.iteration

    def _resume(self, corr: ModelCorrection) -> None:
        """Before the first reference: plan the iteration after ``corr``, unless it is older
        than what is planned or being planned (then ignored)."""
        ahead = [c.iteration for c in (self._queued, self._busy and self._busy.correction)
                 if c is not None]
        if corr.iteration < self.iteration or (ahead and corr.iteration <= max(ahead)):
            planned = max([self.iteration, *[k + 1 for k in ahead]])
            self._log("warn", f"ignoring correction from iteration {corr.iteration}: iteration "
                              f"{planned} is already planned")
        elif self._busy is not None:
            self._queued = corr  # planned when the plan in flight is done
        else:
            self._plan(Plan(corr.iteration + 1, corr))

    def _replan(self, corr: ModelCorrection) -> None:
        k = corr.iteration + 1
        if 0 < self.settings.max_iterations <= k:
            self._log("info", f"correction {corr.iteration} received: iteration limit "
                              f"planner.max_iterations = {self.settings.max_iterations} reached")
            # the last run was learned: nothing to repeat
            self._deadline = self._waiting = None
            self._open = False
            return
        if self._busy is not None:
            self._log("warn", f"ignoring correction from iteration {corr.iteration}: iteration "
                              f"{k} is being planned")
            return
        # The correction came: a retry of its run while the next one is planned would only
        # cross the next reference (and make the simulator run the old one again).
        self._deadline, self._open = None, False
        if self._waiting is not None:
            self._log("info", f"iteration {corr.iteration}: its correction came, its repeat "
                              f"is not started")
            self._waiting = None
        self._plan(Plan(k, corr))

    def _plan(self, plan: Plan) -> None:
        self._busy = plan
        self._emit(plan)

    def _persist(self, corr: ModelCorrection | None) -> None:
        if corr is not None:
            self.planned_from = corr
            self._emit(Persist(corr))

    def _backoff(self, attempt: int) -> int:
        return min(2 ** attempt, MAX_BACKOFF)

    def _ready(self, result: PlanResult, plan: Plan) -> _Ready | PlanResult | Exception:
        """A successful plan shaped as it goes out (a failed one as it is)."""
        if not result.ok:
            return result
        try:
            model = self.model_of(plan.correction)
            ref = outgoing_reference(result.trajectory, model, self.settings.outgoing)
        except Exception as e:  # a model that does not evaluate: reported, never published
            return e
        return _Ready(result, plan.iteration, ref, model)

    def _repeat(self, message: str, now: float) -> None:
        """Run the reference last published again (a WARN report with the retry count)."""
        self.retries += 1
        k = self._last.iteration
        message = f"{message} (retry {self.retries})"
        self._emit(Report("warn", message, {ITERATION_KEY: k, RETRY_KEY: self.retries}))
        self._publish(self._last, now, retry=True)

    def _publish(self, ready: _Ready, now: float, retry: bool = False) -> None:
        """Send ``ready`` now, or after the start check."""
        if not retry:
            self._attempt = self._refusals = 0
        self._last = ready
        self._deadline = None
        if self.settings.start_check:
            self._waiting = _Waiting(ready, retry, now)
            self._waiting_since = None
            return
        self._send(ready, now, retry, None)

    def _send(self, ready: _Ready, now: float, retry: bool, stamp: float | None) -> None:
        k, ref, s = ready.iteration, ready.reference, self.settings
        self._emit(Publish(k, ref, iteration_tag(k), stamp, retry, ready.result))
        self._open = True
        if stamp is not None:
            self._motion_end = stamp + ref.duration
        self._deadline = (now + s.start_delay + ref.duration
                          + s.retry_timeout * self._backoff(self._attempt)
                          if s.retry_timeout > 0 else None)
        self._log("info", f"iteration {k}: published reference, {ref.t.size} points, "
                          f"{ready.result.duration:.4f} s")

    def _report(self, result: PlanResult, k: int, plan_time_s: float) -> None:
        if not result.ok:
            self._error(f"iteration {k}: planning {result.status}: {result.message}", k)
            return
        self._emit(Report("ok", "solved", {
            ITERATION_KEY: k, "status": result.status, DURATION_KEY: result.duration,
            PLAN_TIME_KEY: plan_time_s, "solve_time_s": result.solve_time_s,
            "scp_iterations": result.scp_iterations, **self.settings.report_values}))

    def _say_waiting(self, what: str, now: float) -> None:
        """Log every :data:`WAIT_LOG_S` s what the first reference still waits for."""
        if self._waiting_since is None:
            self._waiting_since = self._waiting_logged = now
        elif now - self._waiting_logged >= WAIT_LOG_S:
            self._waiting_logged = now
            self._log("info", f"iteration {self._pending_iteration()}: waiting "
                              f"{now - self._waiting_since:.0f} s for {what}")

    def _error(self, message: str, k: int) -> None:
        self._emit(Report("error", message, {ITERATION_KEY: k}))

    def _log(self, level: str, text: str) -> None:
        self._emit(Log(level, text))

    def _emit(self, action: Action) -> None:
        self._out.append(action)

    def _take(self) -> list[Action]:
        out, self._out = self._out, []
        return out
