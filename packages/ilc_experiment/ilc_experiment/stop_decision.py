"""Why a learning experiment stopped, as a value: shared by the offline loop, the ROS runner and
the report rebuilt from recordings; the process exit code derives from it."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class StopKind(StrEnum):
    """What ended the experiment (the ``stop_kind`` value of summary.json)."""

    ITERATION_LIMIT = "iteration_limit"  #: the stop rule's number of runs is done
    CONVERGED = "converged"  #: duration and |alpha| settled (the stop rule's early stop)
    PLANNING_FAILED = "planning_failed"  #: the planner found no plan (offline loop)
    RUN_ABORTED = "run_aborted"  #: the protective stop ended a run (offline loop)
    ERROR_REPORTED = "error_reported"  #: a node reported an error on /diagnostics (ROS)
    NODE_DIED = "node_died"  #: a node process exited (ROS)
    STALLED = "stalled"  #: no iteration completed within the stall timeout (ROS)
    INTERRUPTED = "interrupted"  #: SIGINT / SIGTERM
    #: ``ilc-report``: the recordings end without the recorded stop rule stopping (or without
    #: one); the experiment's own decision was not recorded.
    RECORDINGS_END = "recordings_end"


#: Exit status of ``ilc-experiment`` per kind: 0 when the stop rule ended it, 130 on a signal
#: (as a shell reports SIGINT), 1 for a failure (0 for a report of recordings).
EXIT_CODES: dict[StopKind, int] = {
    StopKind.ITERATION_LIMIT: 0,
    StopKind.CONVERGED: 0,
    StopKind.PLANNING_FAILED: 1,
    StopKind.RUN_ABORTED: 1,
    StopKind.ERROR_REPORTED: 1,
    StopKind.NODE_DIED: 1,
    StopKind.STALLED: 1,
    StopKind.INTERRUPTED: 130,
    StopKind.RECORDINGS_END: 0,
}
#: Exit status when an experiment ended without a decision (e.g. no iteration was run).
NO_DECISION_EXIT_CODE = 1


@dataclass(frozen=True)
class StopDecision:
    """``kind`` of stop and ``reason``, the line shown to the user (summary.json
    ``stop_reason``)."""

    kind: StopKind
    reason: str

    @property
    def converged(self) -> bool:
        return self.kind is StopKind.CONVERGED

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.kind]

    def with_prefix(self, prefix: str) -> StopDecision:
        """The same decision, its reason prefixed (e.g. where it was rebuilt from)."""
        return StopDecision(self.kind, f"{prefix}{self.reason}")


def exit_code(decision: StopDecision | None) -> int:
    """Process exit status for ``decision`` (:data:`EXIT_CODES`)."""
    return NO_DECISION_EXIT_CODE if decision is None else decision.exit_code
