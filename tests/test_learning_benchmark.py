"""benchmarks/learning.py: the record definitions of issue 11 (feasible, within 0.5 %, maxima,
final duration error, null where never reached) on hand-made summaries, and the objective
dimension that follows the learner's declared parameters."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from ilc_experiment.summary import ExperimentSummary, IterationRecord, OracleRecord
from ilc_learner.learner_params import LEARNER_PARAMS

SPEC = importlib.util.spec_from_file_location(
    "learning_benchmark", Path(__file__).resolve().parents[1] / "benchmarks" / "learning.py")
bench = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(bench)


def _rec(i, duration, rms, ratio, sat, max_e):
    return IterationRecord(iteration=i, duration_s=duration, rms_tracking_error_rad=rms,
                           max_tracking_error_rad=max_e, max_torque_ratio=ratio,
                           saturated_fraction=sat, dtau_norm=1.0, alpha_norm=1.0,
                           plan_time_s=0.01)


def test_records_follow_the_issue_definitions():
    summary = ExperimentSummary(oracle=OracleRecord(10.0, 0.98), iterations=[
        _rec(0, 8.0, 1.0, 4.0, 0.5, 3.0),
        _rec(1, 9.9, 0.2, 1.0, 0.0, 0.4),     # feasible, but RMS only 1/5 of iteration 0's
        _rec(2, 10.06, 0.05, 0.99, 0.0, 0.1),  # within 2 %, not within 0.5 % (0.6 %)
        _rec(3, 10.04, 0.05, 0.99, 0.0, 0.1),  # within 0.5 %
    ])
    r = bench.evaluate(summary)
    assert r["first_feasible_iteration"] == 1
    assert r["first_within_2_iteration"] == 2
    assert r["first_within_0p5_iteration"] == 3
    assert r["max_saturated_fraction"] == 0.5 and r["max_following_error_rad"] == 3.0
    assert abs(r["final_duration_error"] - 0.004) < 1e-12
    never = bench.evaluate(ExperimentSummary(oracle=OracleRecord(10.0, 0.98), iterations=[
        _rec(0, 8.0, 1.0, 4.0, 0.5, 3.0), _rec(1, 9.0, 0.5, 1.2, 0.01, 1.0)]))
    assert never["first_feasible_iteration"] is None
    assert never["first_within_0p5_iteration"] is None


def test_objectives_follow_the_learner_parameters():
    declared = any(s.name == "learner.objective" for s in LEARNER_PARAMS)
    assert bench.default_objectives() == (["squared", "paper"] if declared else ["squared"])
