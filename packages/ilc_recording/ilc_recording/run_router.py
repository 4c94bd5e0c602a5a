"""The recorder's run rules as a pure class: which message belongs to which run, when a run's
file is finished. No ROS, no files: :class:`RunRouter` takes classified messages and answers
with :class:`Open` / :class:`Write` / :class:`Finish` / :class:`Log` actions (log levels "info"
and "warn") that the recorder node (:class:`ilc_recording.recorder.RunRecorder`) carries out in
order.

Rules (several runs can be open at once):

* A run starts with a :attr:`MessageKind.REFERENCE` (the reference is part of the run it
  starts); its key is the reference's ``header.stamp`` in ns, the run's start time S (0 or None:
  unknown). Its iteration is the reference's tag (``ilc_iteration=<k>`` in ``header.frame_id``,
  :mod:`ilc_ros_common.run_identity`; a repeated run gets ``run_<k>_1``), else the iteration of
  the last correction seen plus one (``first_iteration`` before any correction), or the previous
  run's iteration plus one if that is larger.
* A run is complete when its correction (a :attr:`MessageKind.CORRECTION` keyed by the run's
  iteration) arrives (:attr:`EndReason.CORRECTION`, complete). Its file is finished once its
  last joint states are in too: when a joint state is routed to a run of a later iteration
  (joint states arrive in stamp order, so none of its own is still on the way), else once
  ``grace_s`` s pass after the correction without a message of its own (a later try of its own
  iteration does not end it: the learner's report for it can still come),
  or at :meth:`RunRouter.stop`. A recorder may lag behind the learner on the 1 kHz joint states, so
  samples the learner used can arrive after its correction.
* A correction supersedes every older run still waiting for one, an earlier try of its own
  iteration (a retry's reference tagged with the same iteration) included. Once a try of an
  iteration has its correction, that iteration's correction again (a restarted learner's held
  one, or one learned from a try the planner sent as the first correction crossed it in
  flight) completes no other try: it goes to that try's file while open, else to the newest
  run waiting for a correction (a warning). The first correction is the one the planner
  planned the next iteration from (it ignores later ones), so one run per iteration is
  complete. Which try that is, when the retry's reference came first, the recorder cannot
  tell: the newest takes it (the learner learned it, unless it had finished the first try
  just before the retry came).
* The next reference can arrive before the correction (the planner sends reference i+1 on
  receipt of correction i, and it can overtake it). The older run then stays open while the new
  one records, until its correction arrives, a correction of a later iteration arrives (they
  come in order from one learner), or ``grace_s`` s pass without a message of its own
  (:attr:`EndReason.SUPERSEDED`, not complete) *and* joint states stamped ``grace_s`` s after
  the new run's start (or the newest stamp routed, if later) were routed, once any flow: a
  recorder that lags the 1 kHz stream (wall time passing while it drains a backlog) does not
  give up on a correction that waits in its queue behind the next reference. With no joint
  states flowing (a simulator down), such a run stays open until a later correction or
  :meth:`RunRouter.stop`.
* Each other message goes to one run, by content where that is unambiguous:

  - :attr:`MessageKind.DIAGNOSTICS` keyed by the statuses' iteration: the open run of that
    iteration; an iteration above every open run's belongs to a run not started yet (kept);
  - :attr:`MessageKind.JOINT_STATE` and :attr:`MessageKind.CLOCK` keyed by their stamp t (ns):
    the newest open run with S <= t + ``stamp_tolerance_s`` (or with unknown S), else the
    oldest open run; so run i keeps its samples after S_i + duration (post-roll, idle) until
    the next run's start;
  - everything else, and messages whose key names no open run: the newest open run still
    waiting for its correction, else kept for the next run.

  Kept messages are routed again when the next run starts (they open its file, unless they
  name a still later run), so none is lost; those still kept at stop go to a file
  ``pending_<next iteration:03d>``. Stopping finishes every open run
  (:attr:`EndReason.STOPPED`, or :attr:`EndReason.CORRECTION` if its correction is in).

Times: ``now`` is a monotonic wall time in s (the grace is wall time); stamps are ns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Generic, TypeVar

from ilc_ros_common.protocol_actions import Log

DEFAULT_GRACE_S = 2.0
DEFAULT_STAMP_TOLERANCE_S = 0.01

P = TypeVar("P")  #: what the caller wants written (e.g. topic, bytes, log time)


class MessageKind(Enum):
    """How a message is routed; the key that goes with it is in brackets."""

    REFERENCE = "reference"  #: starts a run [start stamp, ns, or None]
    CORRECTION = "correction"  #: completes the run of its iteration [iteration or None]
    DIAGNOSTICS = "diagnostics"  #: goes to the run of its iteration [iteration or None]
    JOINT_STATE = "joint_state"  #: goes to the run started at or before its stamp [ns or None]
    CLOCK = "clock"  #: like a joint state, but does not finish older runs [ns or None]
    OTHER = "other"  #: goes to the newest run waiting for its correction [ignored]


class EndReason(StrEnum):
    """Why a run's file was finished (the ``end_reason`` metadata value)."""

    CORRECTION = "correction"
    SUPERSEDED = "superseded"
    STOPPED = "stopped"


@dataclass(frozen=True)
class Open:
    """Open a file ``<stem>.mcap`` for ``iteration``; later actions name it by ``file``, a
    number unique to the file (a repeated run has the iteration of an open one)."""

    iteration: int
    stem: str
    file: int = field(default=-1, compare=False)


@dataclass(frozen=True)
class Write(Generic[P]):
    """Write ``payload`` into the open file of ``iteration``."""

    iteration: int
    payload: P
    file: int = field(default=-1, compare=False)


@dataclass(frozen=True)
class Finish:
    """Finish the file of ``iteration``: ``complete`` when its correction is in."""

    iteration: int
    reason: EndReason
    complete: bool
    file: int = field(default=-1, compare=False)


Action = Open | Write | Finish | Log


@dataclass
class _Run:
    iteration: int
    start_ns: int | None
    file: int = -1  #: the file's number in the actions
    corrected: bool = False
    joint_states: int = 0
    deadline: float | None = None  #: monotonic s; set when overtaken or corrected
    #: overtaken before its correction: the joint-state stamp (ns) the routed stream must reach
    #: as well before it gives up (None: no joint states seen yet, wall time alone)
    deadline_ns: int | None = None


class RunRouter(Generic[P]):
    """The run rules of the module docstring. Feed every message to :meth:`route`, call
    :meth:`expire` now and then (it finishes runs whose grace ran out) and :meth:`stop` at the
    end; each returns the actions to carry out, in order. Raises ValueError for a negative
    ``grace_s`` or ``stamp_tolerance_s``."""

    def __init__(self, *, first_iteration: int = 0, grace_s: float = DEFAULT_GRACE_S,
                 stamp_tolerance_s: float = DEFAULT_STAMP_TOLERANCE_S) -> None:
        if not (grace_s >= 0.0 and stamp_tolerance_s >= 0.0):
            raise ValueError(f"grace {grace_s} s and stamp_tolerance {stamp_tolerance_s} s must "
                             "be >= 0")
        self.grace_s = float(grace_s)
        self._tolerance_ns = round(stamp_tolerance_s * 1e9)
        self._next_iteration = int(first_iteration)
        self._iteration: int | None = None
        self._runs: list[_Run] = []  # oldest first
        self._pending: list[tuple[MessageKind, int | None, P]] = []
        self._actions: list[Action] = []
        self._files = 0  # files opened so far
        self._complete: set[int] = set()  # iterations whose file finished with its correction
        self._last_joint_state_ns = -1  # newest joint-state stamp routed to a run

    @property
    def open_iterations(self) -> list[int]:
        """Iterations of the open runs, oldest first."""
        return [r.iteration for r in self._runs]

    @property
    def current_iteration(self) -> int | None:
        """Iteration of the newest run (open or not; None before the first run)."""
        return self._iteration

    @property
    def kept(self) -> int:
        """Messages kept for the next run."""
        return len(self._pending)

    def run_recorded(self, iteration: int, until_ns: int) -> bool:
        """True once run ``iteration`` has its model correction and joint states stamped up to
        ``until_ns`` (ns) were routed, or its file finished complete."""
        if self._learned(iteration) is not None:
            return self._last_joint_state_ns >= until_ns
        return iteration in self._complete

    def route(self, kind: MessageKind, key: int | None, payload: P, now: float, *,
              tag: int | None = None) -> list[Action]:
        """Route one message of ``kind`` with its ``key`` (see :class:`MessageKind`); ``tag``:
        a reference's iteration tag (``ilc_ros_common.run_identity``; None: untagged)."""
        self._expire(now)
        if kind is MessageKind.REFERENCE:
            self._start_run(key, now, tag)
            run = self._runs[-1]
            self._emit(Write(run.iteration, payload, file=run.file))
        elif kind is MessageKind.CORRECTION:
            self._on_correction(key, payload, now)
        else:
            self._route(kind, key, payload, now)
        return self._take()

    def expire(self, now: float) -> list[Action]:
        """Finish the runs whose grace ran out by ``now``."""
        self._expire(now)
        return self._take()

    def stop(self) -> list[Action]:
        """Finish every open run, then write the kept messages to a ``pending_`` file;
        idempotent."""
        for run in list(self._runs):
            self._finish(run, EndReason.CORRECTION if run.corrected else EndReason.STOPPED)
        if self._pending:
            k = self._next_iteration
            f = self._new_file()
            self._emit(Open(k, f"pending_{k:03d}", file=f))
            for _kind, _key, payload in self._pending:
                self._emit(Write(k, payload, file=f))
            self._pending.clear()
            self._emit(Finish(k, EndReason.STOPPED, complete=False, file=f))
        return self._take()

    # -- rules ---------------------------------------------------------------------------------

    def _new_file(self) -> int:
        self._files += 1
        return self._files

    def _emit(self, action: Action) -> None:
        self._actions.append(action)

    def _take(self) -> list[Action]:
        out, self._actions = self._actions, []
        return out

    def _by_iteration(self, k: int | None) -> _Run | None:
        """The newest open run of iteration ``k`` (a repeated run is newer than its first try)."""
        return next((r for r in reversed(self._runs) if r.iteration == k), None)

    def _learned(self, k: int | None) -> _Run | None:
        """The open run of iteration ``k`` that has its correction (one at most)."""
        return next((r for r in self._runs if r.iteration == k and r.corrected), None)

    def _uncorrected(self) -> _Run | None:
        """Newest open run still waiting for its correction (None: kept for the next run)."""
        return next((r for r in reversed(self._runs) if not r.corrected), None)

    def _route(self, kind: MessageKind, key: int | None, payload: P, now: float) -> None:
        """A message that is neither reference nor correction (or one kept for later)."""
        run = None
        if kind in (MessageKind.JOINT_STATE, MessageKind.CLOCK) and key is not None \
                and self._runs:
            run = next((r for r in reversed(self._runs)
                        if r.start_ns is None or key + self._tolerance_ns >= r.start_ns),
                       self._runs[0])
        elif kind is MessageKind.DIAGNOSTICS and self._runs:
            # the try that has its correction, if one does: the learner's report goes with it,
            # however late it comes behind a later try's reference
            run = self._learned(key) or self._by_iteration(key)
            if run is None and key is not None and key > self._runs[-1].iteration:
                self._pending.append((kind, key, payload))  # a run not started yet
                return
        if run is None:
            run = self._uncorrected()
        if run is None:
            self._pending.append((kind, key, payload))
            return
        self._emit(Write(run.iteration, payload, file=run.file))
        if run.deadline is not None:
            # Grace counts from the run's last own message: a recorder lagging the 1 kHz stream
            # (the simulator runs faster than real time) must not close a run mid-tail.
            run.deadline = now + self.grace_s
        if kind is MessageKind.JOINT_STATE:
            run.joint_states += 1
            if key is not None:
                self._last_joint_state_ns = max(self._last_joint_state_ns, key)
            for older in [r for r in self._runs if r.corrected and r.iteration < run.iteration]:
                self._finish(older, EndReason.CORRECTION)  # its samples are in

    def _on_correction(self, k: int | None, payload: P, now: float) -> None:
        run = self._by_iteration(k)
        learned = self._learned(k)
        if learned is not None or (k is not None and k in self._complete):
            self._repeated_correction(k, learned, payload, now)
        elif run is None:
            target = self._uncorrected()
            if target is None:
                self._pending.append((MessageKind.CORRECTION, k, payload))
            else:
                self._emit(Write(target.iteration, payload, file=target.file))
                self._emit(Log("warn", f"model correction for iteration {k} during run "
                                           f"{target.iteration}, which stays open"))
        else:
            # Earlier runs waiting for a correction are superseded, an earlier try of this same
            # iteration included: the newest try open takes the correction (the learner drops a
            # pending try for a newer reference; the first try only if the learner learned it
            # just before the retry's reference came, which the recorder cannot tell).
            for older in [r for r in self._runs[:self._runs.index(run)]
                          if r.iteration <= run.iteration and not r.corrected]:
                self._finish(older, EndReason.SUPERSEDED)
            self._emit(Write(run.iteration, payload, file=run.file))
            run.corrected = True
            if any(r.joint_states for r in self._runs if r.iteration > run.iteration):
                self._finish(run, EndReason.CORRECTION)
            else:
                run.deadline = now + self.grace_s
        if k is not None:
            self._next_iteration = max(self._next_iteration, k + 1)

    def _repeated_correction(self, k: int, learned: _Run | None, payload: P, now: float) -> None:
        """Correction ``k`` again, once a try of ``k`` has its correction (``learned``, still
        open) or was finished complete: it completes no other try. It goes to ``learned``'s
        file, else to the newest run waiting for a correction (which stays open), else it is
        kept for the next run."""
        target = learned if learned is not None else self._uncorrected()
        if target is None:
            self._pending.append((MessageKind.CORRECTION, k, payload))
            return
        self._emit(Write(target.iteration, payload, file=target.file))
        if target is learned:
            if learned.deadline is not None:
                learned.deadline = now + self.grace_s
            self._emit(Log("info", f"model correction for iteration {k} again; run {k} "
                                    "already has it"))
        else:
            self._emit(Log("warn", f"model correction for iteration {k} again: run {k} is "
                                       f"recorded complete already; written to run "
                                       f"{target.iteration}, which stays open"))

    def _start_run(self, start_ns: int | None, now: float, tag: int | None = None) -> None:
        prev = self._runs[-1] if self._runs else None
        if prev is not None and not prev.corrected:
            prev.deadline = now + self.grace_s
            if self._last_joint_state_ns >= 0:  # grace s of stamps into the new run
                prev.deadline_ns = max(self._last_joint_state_ns, start_ns or 0) + \
                    round(self.grace_s * 1e9)
            self._emit(Log("info", f"run {prev.iteration}: next reference before its model "
                                    f"correction; waiting up to {self.grace_s:g} s for it"))
        self._expire(now)
        iteration = self._next_iteration if tag is None else tag
        self._next_iteration = max(self._next_iteration, iteration + 1)
        self._iteration = iteration
        f = self._new_file()
        self._emit(Open(iteration, f"run_{iteration:03d}", file=f))
        self._runs.append(_Run(iteration, start_ns or None, file=f))
        pending, self._pending = self._pending, []
        for kind, key, payload in pending:  # routed again: some may be a later run's
            self._route(kind, key, payload, now)

    def _expire(self, now: float) -> None:
        for run in [r for r in self._runs if r.deadline is not None and r.deadline <= now
                    and (r.corrected or r.deadline_ns is None
                         or self._last_joint_state_ns >= r.deadline_ns)]:
            if run.corrected:
                self._finish(run, EndReason.CORRECTION)
            else:
                self._emit(Log("warn", f"run {run.iteration}: no model correction within "
                                           f"{self.grace_s:g} s of the next reference"))
                self._finish(run, EndReason.SUPERSEDED)

    def _finish(self, run: _Run, reason: EndReason) -> None:
        self._runs.remove(run)
        if reason is EndReason.CORRECTION:
            self._complete.add(run.iteration)
        self._emit(Finish(run.iteration, reason, complete=reason is EndReason.CORRECTION,
                          file=run.file))
