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
