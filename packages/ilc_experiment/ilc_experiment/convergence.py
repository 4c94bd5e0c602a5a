"""When the learning loop stops: iteration limit, or duration and alpha have settled."""

from __future__ import annotations

from dataclasses import dataclass

from ilc_experiment.stop_decision import StopDecision, StopKind
from ilc_experiment.summary import IterationRecord


@dataclass(frozen=True)
class StopRule:
    """Stop after ``max_iterations`` runs, or earlier once for ``patience`` consecutive iterations
    the relative duration change is below ``duration_tol`` and the relative change of |alpha| is
    below ``alpha_tol`` (0 disables the early stop)."""

    max_iterations: int = 5
    duration_tol: float = 0.0
    alpha_tol: float = 0.0
    patience: int = 1

    def should_stop(self, records: list[IterationRecord]) -> StopDecision | None:
        """The decision to stop after ``records`` (None: go on)."""
        if len(records) >= self.max_iterations:
            return StopDecision(StopKind.ITERATION_LIMIT,
                                f"iteration limit ({self.max_iterations}) reached")
        if self.duration_tol <= 0 or len(records) < self.patience + 1:
            return None
        for prev, cur in zip(records[-self.patience - 1:-1], records[-self.patience:]):
            dt = abs(cur.duration_s - prev.duration_s) / max(prev.duration_s, 1e-12)
            da = abs(cur.alpha_norm - prev.alpha_norm) / max(prev.alpha_norm, 1e-12)
            if dt > self.duration_tol or da > self.alpha_tol:
                return None
        return StopDecision(StopKind.CONVERGED,
                            f"converged: duration change < {self.duration_tol:g} and alpha "
                            f"change < {self.alpha_tol:g} for {self.patience} iteration(s)")


def meets_learning_bar(record: IterationRecord, first: IterationRecord, oracle_duration_s: float,
                       *, error_ratio: float = 0.1, duration_tol: float = 0.02) -> bool:
    """Issue 3's learning bar for one iteration: commanded torque within the limits
    (``max_torque_ratio <= 1``), RMS tracking error <= ``error_ratio`` x iteration 0's
    (``first``), duration within ``duration_tol`` (relative) of the oracle's T* (s)."""
    return (record.max_torque_ratio <= 1.0
            and record.rms_tracking_error_rad <= error_ratio * first.rms_tracking_error_rad
            and abs(record.duration_s / oracle_duration_s - 1.0) <= duration_tol)


def first_iteration_at_bar(records: list[IterationRecord], oracle_duration_s: float,
                           within_iterations: int = 5) -> int | None:
    """First iteration in 1..``within_iterations`` meeting :func:`meets_learning_bar`, or None."""
    if not records:
        return None
    for rec in records[1:within_iterations + 1]:
        if meets_learning_bar(rec, records[0], oracle_duration_s):
            return rec.iteration
    return None
