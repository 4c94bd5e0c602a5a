"""StopRule: the iteration limit, and the early stop once duration and |alpha| have settled."""

from __future__ import annotations

import pytest
from ilc_experiment.convergence import StopRule
from ilc_experiment.stop_decision import StopDecision, StopKind, exit_code
from ilc_experiment.summary import IterationRecord


def _rec(it: int, duration: float, alpha: float) -> IterationRecord:
    return IterationRecord(iteration=it, duration_s=duration, rms_tracking_error_rad=0.01,
                           max_tracking_error_rad=0.02, max_torque_ratio=0.99,
                           saturated_fraction=0.0, dtau_norm=0.1, alpha_norm=alpha,
                           plan_time_s=0.05)


def _records(durations: list[float], alphas: list[float]) -> list[IterationRecord]:
    return [_rec(i + 1, d, a) for i, (d, a) in enumerate(zip(durations, alphas, strict=True))]


def _scaled(start: float, rel_changes: list[float]) -> list[float]:
    """``start`` followed by values each changed by the given relative amount."""
    out = [start]
    for r in rel_changes:
        out.append(out[-1] * (1 + r))
    return out


TOL = 0.01


def test_iteration_limit():
    rule = StopRule(max_iterations=3)
    recs = _records([2.0, 1.5, 1.2], [0.0, 1.0, 2.0])
    assert rule.should_stop(recs[:2]) is None
    assert rule.should_stop(recs) == StopDecision(StopKind.ITERATION_LIMIT,
                                                  "iteration limit (3) reached")
    assert rule.should_stop([*recs, _rec(4, 1.1, 3.0)]) is not None
    assert StopRule().should_stop(_records([2.0] * 4, [1.0] * 4)) is None
    assert StopRule().should_stop(_records([2.0] * 5, [1.0] * 5)) is not None


def test_no_records_does_not_stop():
    assert StopRule(max_iterations=2, duration_tol=TOL, alpha_tol=TOL).should_stop([]) is None


def test_early_stop_when_both_changes_below_tolerance():
    rule = StopRule(max_iterations=10, duration_tol=TOL, alpha_tol=TOL, patience=1)
    recs = _records(_scaled(2.0, [-0.2, -0.005]), _scaled(1.0, [0.5, 0.005]))
    assert rule.should_stop(recs[:2]) is None
    decision = rule.should_stop(recs)
    assert decision is not None and decision.converged and decision.exit_code == 0
    assert decision.reason == ("converged: duration change < 0.01 and alpha change < 0.01 for 1 "
                               "iteration(s)")


@pytest.mark.parametrize("d_change, a_change", [
    (-0.005, 0.02),   # duration settled, alpha not
    (-0.02, 0.005),   # alpha settled, duration not
    (-0.02, -0.02),   # neither
    (0.02, 0.0),      # a duration increase counts as a change too
    (0.0, -0.02),     # so does a shrinking alpha
])
def test_no_early_stop_unless_both_settled(d_change, a_change):
    rule = StopRule(max_iterations=10, duration_tol=TOL, alpha_tol=TOL, patience=1)
    recs = _records(_scaled(2.0, [-0.2, d_change]), _scaled(1.0, [0.5, a_change]))
    assert rule.should_stop(recs) is None


def test_separate_tolerances_for_duration_and_alpha():
    recs = _records(_scaled(2.0, [-0.003]), _scaled(1.0, [0.03]))
    assert StopRule(10, duration_tol=0.005, alpha_tol=0.05).should_stop(recs).converged
    assert StopRule(10, duration_tol=0.005, alpha_tol=0.02).should_stop(recs) is None
    assert StopRule(10, duration_tol=0.002, alpha_tol=0.05).should_stop(recs) is None


def test_patience_needs_consecutive_settled_iterations():
    rule = StopRule(max_iterations=20, duration_tol=TOL, alpha_tol=TOL, patience=3)
    small = [0.001, 0.002, 0.001]
    # One settled change, then two, then three in a row.
    recs = _records(_scaled(2.0, [-0.3, *small]), _scaled(1.0, [0.4, *small]))
    assert rule.should_stop(recs[:3]) is None
    assert rule.should_stop(recs[:4]) is None
    decision = rule.should_stop(recs)
    assert decision.kind is StopKind.CONVERGED and decision.reason.endswith("for 3 iteration(s)")
    # A large change inside the last three breaks the streak.
    d = _scaled(2.0, [-0.3, 0.001, -0.05, 0.001, 0.001])
    a = _scaled(1.0, [0.4, 0.001, 0.001, 0.001, 0.001])
    assert rule.should_stop(_records(d, a)) is None
    # Three settled changes after the large one stop again.
    d, a = _scaled(2.0, [-0.3, -0.05, 0.001, 0.001, 0.001]), _scaled(1.0, [0.4] + [0.001] * 4)
    assert rule.should_stop(_records(d, a)).converged


def test_patience_needs_enough_records():
    rule = StopRule(max_iterations=20, duration_tol=TOL, alpha_tol=TOL, patience=2)
    assert rule.should_stop(_records([2.0, 2.0], [1.0, 1.0])) is None   # one change only
    assert rule.should_stop(_records([2.0] * 3, [1.0] * 3)).converged


def test_alpha_growing_from_zero_is_not_settled():
    rule = StopRule(max_iterations=10, duration_tol=TOL, alpha_tol=TOL)
    assert rule.should_stop(_records([2.0, 2.0], [0.0, 0.01])) is None
    assert rule.should_stop(_records([2.0, 2.0], [0.0, 0.0])).converged


def test_zero_duration_tolerance_disables_the_early_stop():
    rule = StopRule(max_iterations=6, duration_tol=0.0, alpha_tol=0.5, patience=1)
    recs = _records([2.0] * 5, [1.0] * 5)  # nothing changes at all
    assert rule.should_stop(recs) is None
    decision = rule.should_stop([*recs, _rec(6, 2.0, 1.0)])
    assert decision.kind is StopKind.ITERATION_LIMIT and not decision.converged


def test_iteration_limit_takes_precedence_over_convergence():
    rule = StopRule(max_iterations=3, duration_tol=TOL, alpha_tol=TOL)
    assert rule.should_stop(_records([2.0] * 3, [1.0] * 3)) == StopDecision(
        StopKind.ITERATION_LIMIT, "iteration limit (3) reached")


@pytest.mark.parametrize("kind, code", [(StopKind.ITERATION_LIMIT, 0), (StopKind.CONVERGED, 0),
                                        (StopKind.PLANNING_FAILED, 1),
                                        (StopKind.ERROR_REPORTED, 1), (StopKind.NODE_DIED, 1),
                                        (StopKind.STALLED, 1), (StopKind.INTERRUPTED, 130),
                                        (StopKind.RECORDINGS_END, 0)])
def test_exit_code_derives_from_the_kind(kind, code):
    assert StopDecision(kind, "why").exit_code == code
    assert exit_code(StopDecision(kind, "why")) == code


def test_no_decision_is_a_failure():
    assert exit_code(None) == 1
