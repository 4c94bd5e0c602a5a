"""A run is learned only if it ran (robot_path.run_acceptance): real runs of the MuJoCo plant
are accepted, and the same runs as a controller that held, stopped or never started would report
them are refused with the joint, the time and the size."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import load_scenario
from robot_path.run_acceptance import check_run


@pytest.fixture(scope="module")
def runs():
    """Iterations 0 and 2 of the 2-DOF scenario: a violent first run and a learned one."""
    result = run_offline(load_scenario("planar2_payload"), 3, with_oracle=False)
    return result.runs


def _held_from(run, t_hold: float):
    """``run`` as a controller holding position from ``t_hold`` s on reports it."""
    q = run.q_m.copy()
    k = int(np.searchsorted(run.t, t_hold))
    q[k:] = q[k]
    return dataclasses.replace(run, q_m=q, qd_m=np.where(np.arange(q.shape[0])[:, None] >= k,
                                                         0.0, run.qd_m))


def test_real_runs_are_accepted(runs):
    learned = runs[2]
    verdict = check_run(learned.run, learned.reference, 0.05)
    assert verdict.accepted, verdict.reason
    assert 0 < verdict.max_tracking_error < 0.05
    first = runs[0]  # tracks badly: accepted only without the tracking test
    assert check_run(first.run, first.reference, 0.0).accepted
    assert not check_run(first.run, first.reference, 0.05).accepted


def test_a_hold_part_way_is_refused(runs):
    data = runs[2]
    held = _held_from(data.run, 0.4 * data.reference.duration)
    verdict = check_run(held, data.reference, 0.05)
    assert not verdict.accepted
    assert "lagged the reference by" in verdict.reason and "joint '" in verdict.reason


def test_an_arm_that_never_moved_is_refused_even_without_the_tracking_test(runs):
    data = runs[2]
    still = _held_from(data.run, 0.0)
    verdict = check_run(still, data.reference, 0.0)
    assert not verdict.accepted and "never left the start" in verdict.reason


def test_a_run_that_stopped_reporting_is_refused(runs):
    data = runs[2]
    keep = data.run.t <= 0.5 * data.reference.duration
    short = dataclasses.replace(data.run, t=data.run.t[keep], q_m=data.run.q_m[keep],
                                qd_m=data.run.qd_m[keep], tau_m=data.run.tau_m[keep],
                                tau_cmd=None, saturated=None, q_ref=None)
    verdict = check_run(short, data.reference, 0.05)
    assert not verdict.accepted and "before the reference's end" in verdict.reason


def test_a_stop_short_of_the_end_is_refused(runs):
    data = runs[2]
    held = _held_from(data.run, data.reference.duration - 0.05)
    verdict = check_run(held, data.reference, 1e-3)
    assert not verdict.accepted
