"""Run assembly from streamed joint-state samples (shared by the learner node and ilc-report)."""

from __future__ import annotations

from array import array
from collections import deque

import numpy as np
import pytest
from ilc_learner.learner import RunRejected
from ilc_learner.run_assembly import assemble_run, samples_since, select_run_samples

DT = 1e-3
NAMES = ("a", "b")


def _samples(t0: float, t1: float, skip: tuple[float, float] | None = None):
    out = []
    for k in range(round((t1 - t0) / DT) + 1):
        t = t0 + k * DT
        if skip and skip[0] <= t <= skip[1]:
            continue
        out.append((t, [t, -t], [1.0, 2.0], [3.0, 4.0]))
    return out


def test_selects_the_run_and_its_post_roll_up_to_the_first_gap_after_it():
    # stream 9.0 .. 11.5 s; run starts at 10 s, lasts 1 s; post-roll 0.2 s, a gap at 11.3 s
    rows = _samples(9.0, 11.5, skip=(11.3, 11.35))
    sel = select_run_samples(reversed(rows), 10.0, 1.0, 0.2, DT)  # any input order
    t = np.array([r[0] for r in sel])
    assert t[0] == pytest.approx(10.0) and np.all(np.diff(t) > 0)
    assert t[-1] == pytest.approx(11.2, abs=1e-9)  # the post-roll, not the samples after it
    run = assemble_run(sel, NAMES, 10.0, 1.0)
    assert run.t[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(run.q_m[:, 0], t)  # positions kept in stamp order


def test_a_post_roll_cut_short_by_a_gap_is_refused_and_one_that_just_ends_is_taken():
    # samples lost (or a restarted simulator) 0.1 s into the 0.2 s post-roll, samples after it
    rows = _samples(9.0, 11.5, skip=(11.1, 11.25))
    with pytest.raises(RunRejected, match=r"post-roll cut short: no joint_states from 11.0990 s "
                                          r"to 11.2510 s, within the 0.2 s after the reference "
                                          r"end at 11.0000 s"):
        select_run_samples(rows, 10.0, 1.0, 0.2, DT)
    # a hold that ends one sample before the post-roll's end (the reference end between two
    # samples), then idle ticks: the post-roll is whole
    rows = _samples(9.0, 11.199) + [(11.219 + 0.02 * k, [0, 0], [0, 0], [0, 0]) for k in range(5)]
    assert select_run_samples(rows, 10.0, 1.0 + 0.0003, 0.2, DT)[-1][0] == pytest.approx(11.199)
    # the stream ends 0.1 s into the post-roll (a bag that ends there): taken as it is
    sel = select_run_samples(_samples(9.0, 11.1), 10.0, 1.0, 0.2, DT)
    assert sel[-1][0] == pytest.approx(11.1)


def test_a_gap_inside_the_run_is_kept_for_the_learner_to_refuse():
    rows = _samples(10.0, 11.2, skip=(10.4, 10.405))
    sel = select_run_samples(rows, 10.0, 1.0, 0.2, DT)
    t = np.array([r[0] for r in sel])
    assert t[-1] == pytest.approx(11.2)
    assert np.max(np.diff(t)) > 5 * DT


def test_wrong_sizes_and_empty_runs_are_rejected():
    rows = _samples(0.0, 0.01)
    rows[3] = (rows[3][0], [0.0], [1.0, 2.0], [3.0, 4.0])
    with pytest.raises(RunRejected, match=r"sample 3 at 0.0030 s has position/velocity/effort "
                                          r"sizes 1/2/2, expected 2"):
        assemble_run(rows, NAMES, 0.0, 0.01)
    with pytest.raises(RunRejected, match=r"no joint_states between 5.000 s and 6.000 s"):
        assemble_run(select_run_samples(rows, 5.0, 1.0, 0.2, DT), NAMES, 5.0, 1.0)


def test_the_tail_of_a_rolling_buffer_gives_the_same_run_as_the_whole_buffer():
    # the learner's buffer: stamp order, array('d') values as the CDR decoder and rclpy give
    buffer = deque((t, array("d", p), array("d", v), array("d", e))
                   for t, p, v, e in _samples(0.0, 11.5, skip=(11.3, 11.35)))
    tail = samples_since(buffer, 10.0 - DT)
    assert tail[0][0] == pytest.approx(10.0 - DT) and tail[-1][0] == pytest.approx(11.5)
    assert samples_since(buffer, 12.0) == [] and len(samples_since(buffer, -1.0)) == len(buffer)
    whole = assemble_run(select_run_samples(buffer, 10.0, 1.0, 0.2, DT), NAMES, 10.0, 1.0)
    run = assemble_run(select_run_samples(tail, 10.0, 1.0, 0.2, DT), NAMES, 10.0, 1.0)
    for a, b in ((whole.t, run.t), (whole.q_m, run.q_m), (whole.tau_m, run.tau_m)):
        np.testing.assert_array_equal(a, b)
    assert run.q_m.shape == (1201, 2) and run.q_m.dtype == float
    np.testing.assert_allclose(run.q_m[:, 1], -(run.t + 10.0), atol=1e-12)  # row order kept
    np.testing.assert_array_equal(run.qd_m, np.tile([1.0, 2.0], (1201, 1)))
