"""The gap rule for a run's joint states: which step between two samples is a gap."""

from __future__ import annotations

#: A step up to this many sample periods is no gap (stamp jitter, a decimated stream).
GAP_PERIODS = 1.5


def gap_limit(period: float, max_gap: float) -> float:
    """Longest step between two samples (s) that is not a gap: :data:`GAP_PERIODS` sample
    periods ``period`` (s), or ``max_gap`` (s, ``learner.max_gap``: the longest gap bridged by
    interpolation) if that is longer."""
    return max(GAP_PERIODS * period, max_gap)
