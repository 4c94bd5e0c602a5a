"""DiagnosticsCollector: per-iteration records assembled from the three nodes' reports."""

from __future__ import annotations

import math

from ilc_experiment.diagnostics_collector import DiagnosticsCollector
from ilc_ros_common.diagnostics_contract import LEARNER_STATUS as LEARNER
from ilc_ros_common.diagnostics_contract import PLANNER_STATUS as PLANNER
from ilc_ros_common.diagnostics_contract import SIM_STATUS as SIM


def _planner(it: int, duration: float = 1.5) -> dict[str, str]:
    return {"iteration": str(it), "duration_s": repr(duration), "plan_time_s": "0.25",
            "status": "optimal"}


def _sim(it: int, rms: float = 0.01) -> dict[str, str]:
    return {"iteration": str(it), "rms_tracking_error_rad": repr(rms),
            "max_tracking_error_rad": "0.03", "max_torque_ratio": "0.98",
            "saturated_fraction": "0.125"}


def _learner(it: int, alpha: float = 0.5) -> dict[str, str]:
    return {"iteration": str(it), "dtau_norm": "0.75", "alpha_norm": repr(alpha)}


REPORTS = {PLANNER: _planner, SIM: _sim, LEARNER: _learner}


def _report(col: DiagnosticsCollector, name: str, it: int, **kw) -> None:
    col.add(name, 0, "ok", REPORTS[name](it, **kw))


def test_record_completes_only_when_all_three_sources_reported():
    col = DiagnosticsCollector()
    _report(col, PLANNER, 1, duration=1.5)
    assert col.pop_completed() == []
    _report(col, SIM, 1, rms=0.01)
    assert col.pop_completed() == []
    _report(col, LEARNER, 1, alpha=0.5)
    (rec,) = col.pop_completed()
    assert rec.iteration == 1
    assert (rec.duration_s, rec.plan_time_s) == (1.5, 0.25)
    assert (rec.rms_tracking_error_rad, rec.max_tracking_error_rad) == (0.01, 0.03)
    assert (rec.max_torque_ratio, rec.saturated_fraction) == (0.98, 0.125)
    assert (rec.dtau_norm, rec.alpha_norm) == (0.75, 0.5)
    assert col.pop_completed() == []  # popped once
    assert col.errors == [] and col.warnings == []


def test_two_reports_of_one_source_do_not_complete_a_record():
    col = DiagnosticsCollector()
    _report(col, PLANNER, 1)
    _report(col, SIM, 1)
    _report(col, SIM, 1)
    _report(col, PLANNER, 1)
    assert col.pop_completed() == []


def test_out_of_order_arrival_across_iterations():
    col = DiagnosticsCollector()
    _report(col, LEARNER, 2, alpha=0.2)
    _report(col, SIM, 1, rms=0.1)
    _report(col, PLANNER, 2, duration=2.0)
    _report(col, LEARNER, 1, alpha=0.1)
    _report(col, SIM, 2, rms=0.2)   # completes iteration 2 first
    _report(col, PLANNER, 1, duration=1.0)
    recs = col.pop_completed()
    assert [r.iteration for r in recs] == [1, 2]  # sorted by iteration
    assert [(r.duration_s, r.rms_tracking_error_rad, r.alpha_norm) for r in recs] == [
        (1.0, 0.1, 0.1), (2.0, 0.2, 0.2)]


def test_iterations_popped_as_they_complete():
    col = DiagnosticsCollector()
    for name in (PLANNER, SIM, LEARNER):
        _report(col, name, 3)
    _report(col, PLANNER, 4)
    assert [r.iteration for r in col.pop_completed()] == [3]
    _report(col, SIM, 4)
    _report(col, LEARNER, 4)
    assert [r.iteration for r in col.pop_completed()] == [4]


def test_errors_are_collected_and_popped():
    col = DiagnosticsCollector()
    col.add(PLANNER, 2, "iteration 1: planning infeasible: no path", {"iteration": "1"})
    col.add(SIM, 3, "stale", {})  # above ERROR counts as an error too
    assert col.pop_errors() == [f"{PLANNER}: iteration 1: planning infeasible: no path",
                                f"{SIM}: stale"]
    assert col.pop_errors() == []
    # An error report carries no figures: it does not count as the source's report.
    _report(col, SIM, 1)
    _report(col, LEARNER, 1)
    assert col.pop_completed() == []
    assert col.warnings == []


def test_warnings_are_collected_and_carry_no_figures():
    col = DiagnosticsCollector()
    col.add(SIM, 1, "run 1 preempted by a new trajectory", _sim(1))
    assert col.warnings == [f"{SIM}: run 1 preempted by a new trajectory"]
    assert col.errors == []
    _report(col, PLANNER, 1)
    _report(col, LEARNER, 1)
    assert col.pop_completed() == []  # the warning did not count as the simulator's report
    _report(col, SIM, 1)
    assert [r.iteration for r in col.pop_completed()] == [1]


def test_report_missing_figures_warns_and_makes_no_record():
    col = DiagnosticsCollector()
    _report(col, PLANNER, 1)
    _report(col, LEARNER, 1)
    incomplete = _sim(1)
    del incomplete["max_torque_ratio"]
    col.add(SIM, 0, "run 1 done", incomplete)
    no_iteration = _sim(1)
    del no_iteration["iteration"]
    col.add(SIM, 0, "run 2 done", no_iteration)
    not_a_number = _sim(1)
    not_a_number["saturated_fraction"] = "np.float64(0.5)"
    col.add(SIM, 0, "run 3 done", not_a_number)
    assert col.warnings == [f"{SIM}: report without the expected figures: run {k} done"
                            for k in (1, 2, 3)]
    assert col.pop_completed() == []
    assert col.errors == []
    _report(col, SIM, 1)  # a good report still completes the iteration
    assert [r.iteration for r in col.pop_completed()] == [1]


def test_duplicates_do_not_emit_twice():
    col = DiagnosticsCollector()
    for name in (PLANNER, SIM, LEARNER):
        _report(col, name, 5)
    for name in (PLANNER, SIM, LEARNER):  # e.g. the same reports replayed from a recording
        _report(col, name, 5)
    assert [r.iteration for r in col.pop_completed()] == [5]
    _report(col, LEARNER, 5)
    assert col.pop_completed() == []


def test_unknown_names_are_ignored():
    col = DiagnosticsCollector()
    col.add("controller_manager: status", 2, "boom", {"iteration": "1"})
    col.add("topt_planner", 1, "prefix only", _planner(1))
    col.add("other: run", 0, "ok", {**_planner(1), **_sim(1), **_learner(1)})
    assert col.errors == [] and col.warnings == []
    assert col.partial == {} and col.pop_completed() == []
    _report(col, PLANNER, 1)
    _report(col, SIM, 1)
    assert col.pop_completed() == []  # the unknown report did not stand in for the learner


def test_an_iteration_whose_report_was_lost_is_emitted_with_nan_once_a_later_one_completes():
    """A node that dies just after a run never sends that run's report; once a later iteration
    is complete, the earlier one comes out with NaN for the lost figures, named in ``lost``."""
    from ilc_ros_common.diagnostics_contract import (
        LEARNER_STATUS,
        PLANNER_STATUS,
        SIM_STATUS,
        STATUS_FIGURES,
    )

    def report(name, it):
        return {"iteration": str(it), **{k: "1.0" for k in STATUS_FIGURES[name]}}

    c = DiagnosticsCollector()
    for name in (PLANNER_STATUS, LEARNER_STATUS):  # iteration 0: the simulator's report lost
        c.add(name, 0, "ok", report(name, 0))
    assert c.pop_completed() == [] and c.lost == []
    for name in (PLANNER_STATUS, SIM_STATUS, LEARNER_STATUS):
        c.add(name, 0, "ok", report(name, 1))
    assert [r.iteration for r in c.pop_completed()] == [1]  # 0's report may still come
    assert c.lost == []
    for name in (PLANNER_STATUS, SIM_STATUS, LEARNER_STATUS):
        c.add(name, 0, "ok", report(name, 2))
    first, third = c.pop_completed()
    assert (first.iteration, third.iteration) == (0, 2)
    assert math.isnan(first.rms_tracking_error_rad) and first.duration_s == 1.0
    assert third.rms_tracking_error_rad == 1.0
    assert c.lost == [f"iteration 0: report lost ({SIM_STATUS}); its figures are NaN"]
