"""LoopProfile: an iteration is reference i to reference i+1 at the runner, split into what the
nodes report about their own wall time; the parts add up to the iteration's wall time."""

from __future__ import annotations

import math

import pytest
from ilc_experiment.loop_profile import LEARNER, PARTS, SIM, LoopProfile


def profile_of_three_iterations() -> LoopProfile:
    prof = LoopProfile(started=10.0)
    for i, t_ref in enumerate((12.0, 12.5, 13.1)):
        prof.add_reference(t_ref)
        prof.add_report(SIM, i, t_ref + 0.3, {"wall_step_s": "0.05", "wall_publish_s": "0.2",
                                              "wall_setup_s": "0.02", "wall_run_s": "0.26"})
        prof.add_report(LEARNER, i, t_ref + 0.35, {"wall_learn_s": "0.03"})
    return prof


def test_iterations_split_the_reference_to_reference_time():
    prof = profile_of_three_iterations()
    its = prof.iterations()
    assert [t.iteration for t in its] == [0, 1]  # the last has no next reference
    first, second = its
    assert first.wall_s == pytest.approx(0.5) and second.wall_s == pytest.approx(0.6)
    assert first.planner_s == pytest.approx(0.5 - 0.35)
    assert second.planner_s == pytest.approx(0.6 - 0.35)
    for t in its:
        assert (t.stepping_s, t.publishing_s, t.sim_setup_s, t.learner_s) == (0.05, 0.2, 0.02,
                                                                              0.03)
        assert t.run_waits_s == pytest.approx(0.26 - 0.05 - 0.2)  # the run's other time
        assert sum(getattr(t, p) for p in PARTS) == pytest.approx(t.wall_s)
    assert first.waiting_s == pytest.approx(0.5 - 0.26 - 0.02 - 0.03 - 0.15)
    assert prof.startup_s == pytest.approx(2.0)
    assert prof.median()["wall_s"] == pytest.approx(0.55)
    data = prof.to_json()
    assert data["startup_s"] == pytest.approx(2.0) and len(data["iterations"]) == 2


def test_first_report_counts_and_missing_reports_give_no_timing():
    prof = profile_of_three_iterations()
    prof.add_report(LEARNER, 0, 99.0, {"wall_learn_s": "9"})  # a repeat does not replace it
    assert prof.iterations()[0].learner_s == 0.03
    empty = LoopProfile(started=0.0)
    empty.add_reference(1.0)
    empty.add_reference(2.0)  # no reports of iteration 0
    assert empty.iterations() == []
    assert math.isnan(empty.median()["wall_s"])
    assert math.isnan(LoopProfile(started=0.0).startup_s)


def test_a_run_goes_from_its_reference_to_the_simulators_next_report():
    prof = LoopProfile(started=0.0)
    assert not prof.run_going  # start-up: no reference yet
    prof.add_reference(1.0)
    assert prof.run_going
    prof.add_report(LEARNER, 0, 1.2, {})  # not the simulator's
    assert prof.run_going
    prof.add_report(SIM, 0, 1.3, {})
    assert not prof.run_going
    prof.add_reference(1.6)  # a repeated run of the same iteration counts as well
    assert prof.run_going
    prof.add_report(SIM, 0, 1.9, {})
    assert not prof.run_going and prof.reports[(SIM, 0)][0] == 1.3  # the first report counts


def test_a_figure_no_node_gives_is_nan_and_counts_as_waiting():
    prof = LoopProfile(started=0.0)
    for i, t_ref in enumerate((1.0, 1.5)):
        prof.add_reference(t_ref)
        prof.add_report(SIM, i, t_ref + 0.3, {})
        prof.add_figures(SIM, i, {"wall_publish_s": "0.1", "iteration": str(i)})
        prof.add_report(LEARNER, i, t_ref + 0.35, {"wall_learn_s": "0.05"})
    (t,) = prof.iterations()
    assert math.isnan(t.stepping_s) and math.isnan(t.run_waits_s) and t.publishing_s == 0.1
    assert t.waiting_s == pytest.approx(0.5 - 0.1 - 0.05 - 0.15)


def test_an_approach_move_is_no_reference_and_its_simulator_report_no_runs():
    prof = LoopProfile(started=0.0)
    for i, t_ref in enumerate((1.0, 2.0)):
        prof.add_reference(t_ref - 0.4, approach=True)  # the approach move before run i
        assert prof.run_going
        prof.add_report(SIM, i, t_ref - 0.2, {"wall_run_s": "9"})
        prof.add_figures(SIM, i, {"wall_step_s": "9", "iteration": str(i)})
        assert not prof.run_going
        prof.add_reference(t_ref)
        assert prof.run_going
        prof.add_report(SIM, i, t_ref + 0.3, {})
        prof.add_figures(SIM, i, {"wall_step_s": "0.05", "wall_publish_s": "0.02",
                                  "wall_setup_s": "0.01", "wall_run_s": "0.2"})
        prof.add_report(LEARNER, i, t_ref + 0.35, {"wall_learn_s": "0.05"})
    assert prof.references == [1.0, 2.0]
    (t,) = prof.iterations()
    assert t.wall_s == 1.0 and t.stepping_s == 0.05 and t.run_waits_s == pytest.approx(0.13)
    assert t.planner_s == pytest.approx(0.65)  # the approach's time is the planner's part
