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

Actions: :class:`Plan` (plan ``iteration`` from ``correction``, then report
:meth:`~PlannerProtocol.plan_finished`), :class:`Publish` (the plan's reference, start time now +
start delay on the node clock, tagged with its iteration), :class:`Report` (a ``/diagnostics``
status), :class:`Persist` (the correction planned from, to the state file) and :class:`Log`.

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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ilc_ros_common.diagnostics_contract import (
    DURATION_KEY,
    ITERATION_KEY,
    PLAN_TIME_KEY,
    RETRY_KEY,
)
from robot_path.model_correction import ModelCorrection
from robot_path.robot_model import RobotModel

from topt_planner.plan_checks import model_correction_problem
from topt_planner.planner import PlanResult

#: wall time between two "waiting for" lines of the start gate, s
WAIT_LOG_S = 5.0
#: a retry waits at most this many times ``retry_timeout``
MAX_BACKOFF = 16


@dataclass(frozen=True)
class Plan:
    """Plan ``iteration`` from ``correction`` (None: alpha = 0, nominal model)."""

    iteration: int
    correction: ModelCorrection | None


@dataclass(frozen=True)
class Publish:
    """Publish the reference of ``result`` tagged ``iteration`` (``retry``: again)."""

    iteration: int
    result: PlanResult = field(compare=False)
    retry: bool = False


@dataclass(frozen=True)
class Report:
    """A planner status on ``/diagnostics``: ``level`` "ok", "warn" or "error"."""

    level: str
    message: str
    values: dict[str, Any]


@dataclass(frozen=True)
class Persist:
    """Keep ``correction`` (the one the reference about to go out was planned from)."""

    correction: ModelCorrection


@dataclass(frozen=True)
class Log:
    """A line for the log (``level``: "info", "warn" or "error")."""

    level: str
    text: str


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
    """

    start_delay: float = 0.5
    recovery_wait: float = 1.0
    retry_timeout: float = 10.0
    max_iterations: int = 0
    hybrid: bool = False
    report_values: dict[str, Any] = field(default_factory=dict)


class PlannerProtocol:
    """The rules of the module docstring for ``robot`` (the nominal model: joints and limits)."""

    def __init__(self, robot: RobotModel, settings: ProtocolSettings) -> None:
        self.robot = robot
        self.settings = settings
        #: the last iteration planned and published (or resumed to)
        self.iteration = 0
        self.started = False  #: the first reference went out
        self.retries = 0  #: retries published so far
        #: the correction the last published plan (or the resumed one) came from
        self.planned_from: ModelCorrection | None = None
        self._busy: Plan | None = None  # the plan in flight
        self._queued: ModelCorrection | None = None  # a resume waiting for the plan in flight
        self._first: tuple[PlanResult, int, float] | None = None  # (result, iteration, wall s)
        self._last: tuple[PlanResult, int] | None = None  # the reference last published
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
        if isinstance(result, Exception):
            self._error(f"iteration {k}: planning failed: {type(result).__name__}: {result}", k)
        elif not self.started:
            self._first = (result, k, plan_time_s)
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
                self._publish(result, k, now)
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
        result, k, plan_time = self._first
        self._first = None
        self.started = True
        self._report(result, k, plan_time)
        self._publish(result, k, now)
        return self._take()

    def tick(self, now: float) -> list[Action]:
        """The retry timer's tick: publish the last reference again when its correction is
        overdue."""
        if self._deadline is None or now < self._deadline:
            return []
        result, k = self._last
        self.retries += 1
        self._attempt += 1
        waited = self.settings.retry_timeout * self._backoff(self._attempt - 1)
        message = (f"iteration {k}: no model correction {waited:g} s after the run's expected "
                   f"end; publishing its reference again (retry {self.retries})")
        self._log("warn", message)
        self._emit(Report("warn", message, {ITERATION_KEY: k, RETRY_KEY: self.retries}))
        self._publish(result, k, now, retry=True)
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
            self._deadline = None  # the last run was learned: nothing to repeat
            return
        if self._busy is not None:
            self._log("warn", f"ignoring correction from iteration {corr.iteration}: iteration "
                              f"{k} is being planned")
            return
        # The correction came: a retry of its run while the next one is planned would only
        # cross the next reference (and make the simulator run the old one again).
        self._deadline = None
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

    def _publish(self, result: PlanResult, k: int, now: float, retry: bool = False) -> None:
        if not result.ok:
            return
        if not retry:
            self._attempt = 0
        self._emit(Publish(k, result, retry))
        self._last = (result, k)
        s = self.settings
        self._deadline = (now + s.start_delay + result.trajectory.t[-1]
                          + s.retry_timeout * self._backoff(self._attempt)
                          if s.retry_timeout > 0 else None)
        self._log("info", f"iteration {k}: published reference, {result.trajectory.t.size} "
                          f"points, {result.duration:.4f} s")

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
        self._log("error", message)
        self._emit(Report("error", message, {ITERATION_KEY: k}))

    def _log(self, level: str, text: str) -> None:
        self._emit(Log(level, text))

    def _emit(self, action: Action) -> None:
        self._out.append(action)

    def _take(self) -> list[Action]:
        out, self._out = self._out, []
        return out
