"""The learner node's protocol as a pure class: which joint states make a run, when it is learned,
refused or published again. No ROS: :class:`LearnerProtocol` takes events (a reference, a batch
of joint states, a correction seen on the topic, a timer tick, the persisted state) and answers
with :class:`Publish` / :class:`Report` / :class:`Persist` / :class:`Log` actions that the node
(:mod:`ilc_learner.learner_node`) carries out in order.

Rules:

* A run is the joint states stamped from the reference's start S (its ``header.stamp``) to its
  end, plus up to ``post_roll`` s of the controller holding the last point (the zero-phase filter
  needs them to learn the end of the path; :mod:`ilc_learner.run_assembly`). Joint states are
  kept in a rolling buffer of ``buffer_seconds``, so a reference that arrives after its first
  samples still finds them (a replayed bag). Joint states that go back in time (a restarted
  simulator) drop the buffered samples at or after their stamp. Joint states as a driver
  publishes them (its own joint order, extra joints such as gripper fingers) give the model's
  joints by name (:class:`robot_path.joint_selection.JointSelection`); a message that lacks a
  model joint, repeats one or holds arrays of another size than its names is ignored, the first
  reported (ERROR). Efforts are taken in the published unit and turned into N m with
  ``robot.effort_scale`` when a run is assembled.
* An approach move (``ilc_approach=<k>``, :mod:`ilc_ros_common.run_identity`: the planner's
  move from where the arm is to the path start before run k) is never learned: it makes no
  pending run and leaves a pending one alone, and its joint states (its window plus
  ``post_roll``) are claimed, not joint states without a reference.
* A reference's iteration is its ``ilc_iteration=<k>`` tag, else one more than the newest
  correction known (:mod:`ilc_ros_common.run_identity`). A reference that cannot be used (bad
  points, start 0, longer than the buffer) is refused. A new reference while a run is pending
  replaces it (a retry, or the planner moved on).
* The pending run is learned once its post-roll is in; on the deadline (``run_timeout`` wall s
  after its expected end) it is learned if its samples reach the reference end, else refused.
  A run with a gap, missing samples, wrong sizes or non-finite values is refused (ERROR, nothing
  learned), and so is a run that did not run (:func:`robot_path.run_acceptance.check_run`: it
  never left the start, or, with ``max_tracking_error`` > 0 rad, it lagged the reference by more
  or stopped short of its end). A learned run gives one :class:`Publish` of its
  :class:`ModelCorrection` (alpha and, in hybrid mode, the identification of the same run),
  after a :class:`Persist` of it.
* The previous alpha of run k is the newest correction before k: learned here, seen on the
  correction topic (held by another publisher), or resumed from the state file. A resumed
  correction is published again (hybrid: with its identification recomputed from the restored
  normal equations), so that a planner restarted while the learner was down resumes from it.
* A try of the iteration this learner last learned and published (a retry, or a restarted
  planner's resume, that crossed its correction in flight) is not learned again (WARN): its
  correction is published again, so the correction the planner planned the next run from stays
  that run's previous alpha. In hybrid mode that needs its identification: a step resumed
  without the normal equations is published alpha only, and a try of its iteration is learned.
  A try of an older iteration (a planner that went back) is learned.
* Joint states without a reference: samples after the newest run's window while no run is
  pending are unclaimed. If the robot moves in them (a joint faster than :data:`REST_SPEED`
  between two samples) and they go on for longer than a run (the newest reference's duration
  plus ``post_roll``, counted from the first motion), that is reported once (WARN): a run whose
  reference did not arrive. Before any reference the check is made when the first one arrives,
  on the samples before its start. A reference replaced before any joint state of its window
  arrived is reported (WARN); one whose deadline passes with none is refused saying so.

Every :class:`Report` is stamped (s: the newest joint state's, or the run's end) and its values
hold the iteration. Every refusal is a :class:`Report` at level "error" whose message starts with
``iteration <k>: refusing to learn: `` and whose values are ``{ITERATION_KEY: k}``; a report at
"warn" or "error" is logged by the node as it publishes it (no :class:`Log` of its own).

Times: ``now`` is a monotonic wall time in s (deadlines are wall time: a run whose clock stopped
must still end); stamps are s of the joint states' clock; positions rad, velocities rad/s,
efforts in the published unit (N m times ``1 / robot.effort_scale``).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from ilc_ros_common.diagnostics_contract import ALPHA_NORM_KEY, DTAU_NORM_KEY, ITERATION_KEY
from ilc_ros_common.protocol_actions import Log, Report
from ilc_ros_common.run_identity import reference_iteration, tagged_approach
from ilc_ros_common.speedups.profile import PROFILE, WALL_LEARN_KEY
from robot_path.joint_selection import JointSelection, JointSelectionError
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import NormalEquations, ParametricError
from robot_path.params import ParamsError
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.reference import JointReference
from robot_path.run_acceptance import check_run

from ilc_learner.learner import LearnResult, ModelCorrectionLearner, RunRejected
from ilc_learner.run_assembly import JointSample, assemble_run, samples_since, select_run_samples

#: Joint speed (rad/s, between two unclaimed samples) above which the robot counts as moving.
REST_SPEED = 0.05
#: Corrections kept by iteration, for the previous alpha of a run older than the newest.
KEEP_CORRECTIONS = 5
#: Fewest joint states the buffer must hold.
MIN_BUFFER = 100


@dataclass(frozen=True)
class Publish:
    """Publish ``correction`` on the correction topic (transient local: held for late joiners),
    stamped ``stamp`` (s: the newest joint state's when it was learned; 0 if none yet)."""

    correction: ModelCorrection
    stamp: float = 0.0


@dataclass(frozen=True)
class Persist:
    """Write the state file: the newest ``correction`` (learned at ``stamp``, s) and (hybrid) the
    identification's normal ``equations``."""

    correction: ModelCorrection
    equations: NormalEquations | None
    stamp: float = 0.0


Action = Publish | Report | Persist | Log


@dataclass
class PendingRun:
    """A reference waiting for its joint states: start ``start`` (s), ``deadline`` (wall s)."""

    reference: JointReference
    start: float
    iteration: int
    deadline: float


@dataclass
class _Unclaimed:
    """Joint states after the newest run's window while no run is pending."""

    previous: tuple[float, Sequence[float]] | None = None  #: newest unclaimed (stamp, position)
    moving_since: float | None = None  #: stamp where the robot started moving in them
    reported: bool = False


class LearnerProtocol:
    """The rules of the module docstring around ``learner``; ``dt`` the controller period (s),
    ``run_timeout`` (wall s), ``buffer_seconds`` (s of samples), ``post_roll`` (s) and
    ``max_tracking_error`` (rad, 0: no lag test) as the ``learner.*`` parameters,
    ``effort_scale`` as ``robot.effort_scale`` (N m per published effort unit: one value or one
    per joint). Every event method returns the actions to carry out, in order. Raises
    :class:`ParamsError` for a buffer of fewer than :data:`MIN_BUFFER` samples, a negative
    ``max_tracking_error`` or a bad ``effort_scale``."""

    def __init__(self, learner: ModelCorrectionLearner, dt: float, *, run_timeout: float,
                 buffer_seconds: float, post_roll: float, max_tracking_error: float = 0.0,
                 effort_scale: float | Sequence[float] = 1.0) -> None:
        n_buf = int(buffer_seconds / dt)
        if n_buf < MIN_BUFFER:
            raise ParamsError(f"learner.buffer_seconds = {buffer_seconds} s holds fewer than "
                              f"{MIN_BUFFER} joint states at {1 / dt:g} Hz")
        if not max_tracking_error >= 0:
            raise ParamsError(f"learner.max_tracking_error must be >= 0 rad (0: no lag test), "
                              f"got {max_tracking_error}")
        self.learner = learner
        self.names = learner.joint_names
        try:
            self.selection = JointSelection(self.names, effort_scale)
        except JointSelectionError as e:
            raise ParamsError(str(e)) from None
        self.max_tracking_error = float(max_tracking_error)
        self.dt = float(dt)
        self.timeout = float(run_timeout)
        self.buffer_seconds = float(buffer_seconds)
        self.post_roll = max(0.0, float(post_roll))
        self.buffer: deque[JointSample] = deque(maxlen=n_buf)
        self.pending: PendingRun | None = None
        self.previous: PathCorrection | None = None  #: the newest correction known
        self._history: dict[int, PathCorrection] = {}  # recent corrections by iteration
        self._held: Publish | None = None  # what this learner published last
        self._bad_names_reported = False
        self._claimed_until = -math.inf  # end (s) of the newest run's window
        self._last_duration: float | None = None  # the newest reference's duration, s
        self._unclaimed = _Unclaimed()
        self._actions: list[Action] = []

    @property
    def last_iteration(self) -> int | None:
        """Iteration of the newest correction known (None before any)."""
        return None if self.previous is None else self.previous.iteration

    def previous_for(self, iteration: int) -> PathCorrection | None:
        """The alpha run ``iteration`` was planned with: the newest correction before it."""
        older = [k for k in self._history if k < iteration]
        return self._history[max(older)] if older else None

    # -- events --------------------------------------------------------------------------------

    def resume(self, correction: PathCorrection, source: str,
               equations: NormalEquations | None = None, equations_problem: str = ""
               ) -> list[Action]:
        """Adopt the persisted ``correction`` (read from ``source``) and, in hybrid mode, the
        identification's normal ``equations`` up to it (None: ``equations_problem`` says why
        there are none), and publish it again for a restarted planner."""
        self._adopt(correction, source)
        identifier = self.learner.identifier
        if self.previous is None:
            return self._take()
        identified = None
        if identifier is not None:
            try:
                if equations is None:
                    raise ParametricError(equations_problem or "no normal equations stored")
                identifier.restore(equations, through=self.previous.iteration)
                self._emit(Log("info", f"resuming the identification after iteration "
                                       f"{identifier.iteration} ({identifier.rows} rows, from "
                                       f"{source})"))
                identified = identifier.solve(self.previous.iteration)
            except ParametricError as e:
                self._error(f"hybrid identification starts over from the next run: {e}", -1)
        self._publish(Publish(ModelCorrection(self.previous, identified), self._newest_stamp()))
        return self._take()

    def error(self, message: str) -> list[Action]:
        """A problem of the node's own (e.g. a state file it cannot read or write): reported at
        ERROR, for no iteration."""
        self._error(message, -1)
        return self._take()

    def correction_seen(self, correction: PathCorrection) -> list[Action]:
        """A correction on the topic (ours, or held by another publisher when we started)."""
        self._adopt(correction, "ilc/model_correction")
        return self._take()

    def reference(self, reference: JointReference | None, start: float, frame_id: str,
                  now: float, problem: str = "") -> list[Action]:
        """A reference starting at ``start`` (s; 0: on receipt) tagged by ``frame_id`` (its
        ``header.frame_id``), received at wall time ``now``; ``reference`` None: it could not
        be read (``problem`` says why). An approach move is not learned (module docstring)."""
        approach = tagged_approach(frame_id)
        if approach is not None:
            self._approach(approach, reference, start)
            return self._take()
        iteration = reference_iteration(frame_id, self.last_iteration)
        if self._holds_all_for(iteration):
            self._repeated_run(iteration)  # a pending run stays: the robot may still run it
            return self._take()
        if self.pending is not None:
            self._replaced(self.pending, iteration)
        if reference is None:
            self._refuse(iteration, f"unusable reference: {problem}")
        elif start == 0.0:
            self._refuse(iteration, "reference has header.stamp 0 (start on receipt): the run's "
                                    "start time cannot be told from joint_states")
        elif reference.duration + self.post_roll > self.buffer_seconds:
            self._refuse(iteration, f"reference lasts {reference.duration:.3f} s, longer than "
                                    f"the joint-state history learner.buffer_seconds = "
                                    f"{self.buffer_seconds:g} s")
        else:
            self._check_unclaimed(start, reference.duration)
            self._last_duration = reference.duration
            self.pending = PendingRun(reference, start, iteration, now + reference.duration
                                      + self.post_roll + self.timeout)
            self._try_complete()
        return self._take()

    def driver_joint_states(self, names: Sequence[str], samples: Iterable[JointSample]
                            ) -> list[Action]:
        """Joint states ``(stamp, position, velocity, effort)`` of the joints ``names`` in
        this order (a driver's: another order, extra joints), in arrival order: the model's
        joints are taken by name; a message that cannot give them is ignored, the first such
        reported."""
        sel = self.selection
        try:
            index = sel.index(names)
        except JointSelectionError as e:
            self._bad_joint_states(f"ignoring joint_states: {e}")
            return self._take()
        n = len(names)
        selected = []
        for t, q, qd, tau in samples:
            if not len(q) == len(qd) == len(tau) == n:
                self._bad_joint_states(f"ignoring joint_states: {n} names, {len(q)}/{len(qd)}/"
                                       f"{len(tau)} position/velocity/effort values")
                continue
            selected.append((t, *(np.asarray(v, float)[index] for v in (q, qd, tau))))
        return self.joint_states(selected)  # with what was reported here

    def joint_states(self, samples: Iterable[JointSample]) -> list[Action]:
        """Joint states ``(stamp, position, velocity, effort)`` of the model's joints in its
        order, in arrival order (effort in the published unit)."""
        buf = self.buffer
        for sample in samples:
            t = sample[0]
            if buf and t < buf[-1][0]:
                # The clock went back (a restarted simulator): what is buffered after t is stale.
                while buf and buf[-1][0] >= t:
                    buf.pop()
                self._unclaimed = _Unclaimed()
            buf.append(sample)
            p = self.pending
            if p is not None:
                if t >= self._post_end(p):
                    self._try_complete()
            elif t > self._claimed_until:
                self._watch_unclaimed(t, sample[1])
        return self._take()

    def tick(self, now: float) -> list[Action]:
        """The timer, at wall time ``now``: a pending run past its deadline is learned if its
        samples reach the reference end, else refused."""
        p = self.pending
        if p is None or now <= p.deadline:
            return self._take()
        self._try_complete(final=True)  # joint states stopped after the reference end
        if self.pending is p:
            self._end_pending()
            end = p.start + p.reference.duration
            if not self._has_samples_from(p.start):
                newest = f"newest at {self.buffer[-1][0]:.3f} s" if self.buffer else "none yet"
                why = (f"reference not matched with joint_states: none stamped from "
                       f"{p.start:.3f} s to {end:.3f} s within learner.run_timeout ({newest})")
            else:
                why = (f"incomplete run: joint_states end at {self.buffer[-1][0]:.3f} s, the "
                       f"reference ends at {end:.3f} s")
            self._refuse(p.iteration, why)
        return self._take()

    # -- rules ---------------------------------------------------------------------------------

    def _emit(self, action: Action) -> None:
        self._actions.append(action)

    def _take(self) -> list[Action]:
        out, self._actions = self._actions, []
        return out

    def _keep(self, corr: PathCorrection) -> None:
        self._history[corr.iteration] = corr
        for k in sorted(self._history)[:-KEEP_CORRECTIONS]:
            del self._history[k]
        if self.previous is None or corr.iteration >= self.previous.iteration:
            self.previous = corr

    def _adopt(self, corr: PathCorrection, source: str) -> None:
        """Keep a correction learned elsewhere (wire, state file) if it fits the robot."""
        if tuple(corr.joint_names) != self.names or corr.iteration in self._history:
            return
        newest = self.previous is None or corr.iteration > self.previous.iteration
        self._keep(corr)
        if newest:
            self._emit(Log("info", f"resuming after iteration {corr.iteration} (correction "
                                   f"from {source})"))

    def _run_end(self, p: PendingRun) -> float:
        """Stamp the last sample of the run proper must reach (reference end), s."""
        return p.start + p.reference.duration - 0.5 * self.dt

    def _post_end(self, p: PendingRun) -> float:
        """Stamp that completes the post-roll, s."""
        return p.start + p.reference.duration + self.post_roll - 0.5 * self.dt

    def _has_samples_from(self, start: float) -> bool:
        return bool(self.buffer) and self.buffer[-1][0] >= start - 0.5 * self.dt

    def _end_pending(self) -> None:
        """The pending run is over (learned, refused, replaced): its window is claimed."""
        p, self.pending = self.pending, None
        if p is not None:
            self._claimed_until = max(self._claimed_until, self._post_end(p))
        self._unclaimed = _Unclaimed()

    def _try_complete(self, final: bool = False) -> None:
        """Learn from the pending run once its post-roll is in (``final``: once it reached the
        reference end, on the deadline)."""
        p = self.pending
        if p is None or not self.buffer:
            return
        need = self._run_end(p) if final else self._post_end(p)
        if self.buffer[-1][0] < need:
            return
        self._end_pending()
        try:
            with PROFILE.timed(WALL_LEARN_KEY):  # the profile report's figure, off by default
                result = self._learn(p)
        except (RunRejected, CorrectionError, ValueError) as e:
            self._refuse(p.iteration, str(e))
            return
        self._keep(result.correction)
        step = ModelCorrection(result.correction, result.parametric)
        identifier = self.learner.identifier
        self._emit(Persist(step, None if identifier is None else identifier.state(),
                           self._newest_stamp()))
        d = result.diagnostics
        values = {ITERATION_KEY: p.iteration, DTAU_NORM_KEY: result.dtau_norm,
                  ALPHA_NORM_KEY: result.alpha_norm, "samples_used": d.samples_used,
                  "alpha_change_norm": d.alpha_change_norm,
                  "reference_duration_s": d.reference_duration_s}
        if result.parametric is not None:
            values["residual_norm"] = result.residual_norm
            values.update({f"id.{k}": v for k, v in result.parametric.figures().items()})
        self._emit(Report("ok", "learned", values, p.start + p.reference.duration))
        self._publish(Publish(step, self._newest_stamp()))
        self._emit(Log("info", f"iteration {p.iteration}: learned alpha from {d.samples_used} "
                               f"samples, |dtau| {result.dtau_norm:.3f} N m, |alpha| "
                               f"{result.alpha_norm:.3f} N m"))

    def _learn(self, p: PendingRun) -> LearnResult:
        """The run of ``p`` assembled from the buffer, checked and learned from; raises
        :class:`RunRejected` (or the learner's errors) for a run it refuses."""
        learner = self.learner
        # The run is at the buffer's end: a long buffer is not scanned every run.
        rows = select_run_samples(samples_since(self.buffer, p.start - self.dt), p.start,
                                  p.reference.duration, self.post_roll, self.dt, learner.max_gap)
        run = assemble_run(rows, self.names, p.start, p.reference.duration)
        if not self.selection.identity:  # published unit -> N m
            run = dataclasses.replace(run, tau_m=run.tau_m * self.selection.effort_scale)
        verdict = check_run(run, p.reference, self.max_tracking_error)
        if not verdict.accepted:
            raise RunRejected(f"the run did not follow its reference: {verdict.reason}")
        return learner.learn(run, p.reference, self.previous_for(p.iteration), p.iteration)

    def _publish(self, action: Publish) -> None:
        """Publish a correction and hold it for :meth:`_repeated_run`."""
        self._emit(action)
        self._held = action

    def _newest_stamp(self) -> float:
        """Stamp of the newest joint state, s (0 before any)."""
        return self.buffer[-1][0] if self.buffer else 0.0

    def _holds_all_for(self, iteration: int) -> bool:
        """True if ``iteration`` is the newest correction's and this learner published it (and,
        hybrid, its identification): it can publish again all the planner needs for it."""
        if self._held is None or iteration != self.last_iteration:
            return False
        held = self._held.correction
        return held.iteration == iteration and (
            self.learner.identifier is None or held.identified is not None)

    def _repeated_run(self, iteration: int) -> None:
        """A try of the iteration this learner last learned: not learned again. A second
        correction would differ from the one the planner planned the next iteration from (it
        ignores later ones), yet become the previous alpha of that next run. The held
        correction is published again instead, so the loop goes on even if the planner lost
        it."""
        self._publish(self._held)
        self._status("warn", f"iteration {iteration}: repeated run not learned: iteration "
                             f"{iteration} was learned already; its correction is published "
                             "again", iteration)

    def _replaced(self, p: PendingRun, iteration: int) -> None:
        """The pending run ``p`` is replaced by a reference of ``iteration``."""
        text = (f"iteration {p.iteration}: run replaced by a new reference (iteration "
                f"{iteration}) before it completed")
        if self._has_samples_from(p.start):
            self._emit(Log("warn", text))
        else:
            self._status("warn", f"{text}: reference not matched with joint_states, none "
                                 f"stamped from {p.start:.3f} s arrived", p.iteration)
        self._end_pending()

    def _approach(self, iteration: int, reference: JointReference | None, start: float) -> None:
        """An approach move before run ``iteration``, starting at ``start`` (s; 0: at the
        newest joint state): its joint states are claimed, nothing is learned."""
        self._emit(Log("info", f"approach move before iteration {iteration}: not learned"))
        if reference is None:
            return
        start = start if start > 0 else self._newest_stamp()
        if self._last_duration is not None:  # motion before it, longer than a run?
            self._check_unclaimed(start, self._last_duration)
        # else the first run's reference checks the motion before the approach
        self._claimed_until = max(self._claimed_until,
                                  start + reference.duration + self.post_roll)

    def _watch_unclaimed(self, t: float, position: Sequence[float]) -> None:
        """An unclaimed joint state at stamp ``t``: see the module docstring."""
        u = self._unclaimed
        prev, u.previous = u.previous, (t, position)
        if prev is None or u.reported:
            return
        if u.moving_since is None:
            step = t - prev[0]
            if step <= 0 or not any(abs(a - b) > REST_SPEED * step
                                    for a, b in zip(position, prev[1])):
                return
            u.moving_since = t
        if self._last_duration is not None and \
                t - u.moving_since > self._last_duration + self.post_roll:
            self._report_unclaimed(u.moving_since, t, self._last_duration)

    def _check_unclaimed(self, start: float, duration: float) -> None:
        """Before a run starting at ``start`` (s) lasting ``duration`` (s): report the unclaimed
        joint states before it if they moved for longer than a run."""
        u = self._unclaimed
        if not u.reported and u.moving_since is not None and u.previous is not None:
            until = min(u.previous[0], start - 0.5 * self.dt)
            if until - u.moving_since > duration + self.post_roll:
                self._report_unclaimed(u.moving_since, until, duration)
        self._unclaimed = _Unclaimed()

    def _bad_joint_states(self, message: str) -> None:
        """Joint states that cannot give the model's joints: the first is reported."""
        if not self._bad_names_reported:
            self._bad_names_reported = True
            self._error(message, -1)

    def _report_unclaimed(self, since: float, until: float, duration: float) -> None:
        self._unclaimed.reported = True
        self._status("warn", f"joint_states without a reference: the robot moves in those "
                             f"stamped from {since:.3f} s to {until:.3f} s, longer than a run "
                             f"({duration:.3f} s + learner.post_roll); was its reference lost?",
                     -1)

    def _refuse(self, iteration: int, why: str) -> None:
        self._error(f"iteration {iteration}: refusing to learn: {why}", iteration)

    def _error(self, message: str, iteration: int) -> None:
        self._status("error", message, iteration)

    def _status(self, level: str, message: str, iteration: int) -> None:
        """Report ``message`` at ``level`` ("warn" or "error"; the node logs it), stamped
        with the newest joint state's time."""
        self._emit(Report(level, message, {ITERATION_KEY: iteration}, self._newest_stamp()))
