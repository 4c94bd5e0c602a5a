"""The learner on joint states as real robots publish them: jittered stamps, a publish rate below
the controller rate, lost samples, a delayed torque (issue 10, item 6).

Each case doctors a synthetic run of the planar2 model with a planted path mismatch and compares
the learned alpha with the one learned from the clean 1 kHz run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ilc_learner.correction import CorrectionWeights
from ilc_learner.learner import ModelCorrectionLearner, RunRejected
from ilc_learner.stamp_resampling import uniform_run
from robot_path.measured_run import MeasuredRun

WEIGHTS = CorrectionWeights(0.0, 0.0, 2.0)


def mismatch(s: np.ndarray) -> np.ndarray:
    return np.column_stack([1.0 + 2.0 * np.sin(2 * np.pi * s), -0.5 + np.cos(np.pi * s)])


def learner(robot, path, **kw) -> ModelCorrectionLearner:
    return ModelCorrectionLearner(robot, path, WEIGHTS, 20.0, 201, **kw)


def keep(run: MeasuredRun, mask: np.ndarray, t: np.ndarray | None = None) -> MeasuredRun:
    return dataclasses.replace(run, t=(run.t if t is None else t)[mask], q_m=run.q_m[mask],
                               qd_m=run.qd_m[mask], tau_m=run.tau_m[mask], q_ref=None)


@pytest.fixture(scope="module")
def clean(make_run):
    return make_run(scale=4.0, mismatch=mismatch)


@pytest.fixture(scope="module")
def clean_alpha(robot, path, clean) -> np.ndarray:
    return learner(robot, path).learn(clean.run, clean.reference, None, 0).correction.alpha


def _err(alpha: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(alpha - ref).max())


def test_jittered_stamps_are_resampled(robot, path, clean, clean_alpha) -> None:
    rng = np.random.default_rng(1)
    t = clean.run.t + np.clip(rng.standard_normal(clean.run.t.size) * 20e-6, -4e-4, 4e-4)
    run = keep(clean.run, np.ones(t.size, bool), t)
    _, resampled = uniform_run(run, 1e-3, 0.01)
    assert resampled  # 20 us jitter exceeds the 1 % tolerance of a 1 ms period
    # taken as true sample times: interpolated at the stamps, the jitter acts as noise
    at_stamps = learner(robot, path).learn(run, clean.reference, None, 0)
    assert 0.05 < _err(at_stamps.correction.alpha, clean_alpha) < 0.5  # N m (3 N m mismatch)
    # within a 40 % tolerance: stamp jitter of periodic samples, snapped to the period grid
    snapped = learner(robot, path, period_tolerance=0.4).learn(run, clean.reference, None, 0)
    e_snap = _err(snapped.correction.alpha, clean_alpha)
    assert e_snap < 0.01 and e_snap < _err(at_stamps.correction.alpha, clean_alpha) / 20
    # a 0.3 % deviation stays within the tolerance: taken as it is
    small = clean.run.t.copy()
    small[100] += 3e-6
    assert not uniform_run(dataclasses.replace(clean.run, t=small), 1e-3, 0.01)[1]


def test_lower_publish_rate(robot, path, clean, clean_alpha) -> None:
    k = np.arange(clean.run.t.size)
    for m in (2, 4):  # 500 Hz, 250 Hz
        run = keep(clean.run, k % m == 0)
        res = learner(robot, path).learn(run, clean.reference, None, 0)
        assert res.diagnostics.sample_period_s == pytest.approx(m * 1e-3)
        assert _err(res.correction.alpha, clean_alpha) < 0.3  # N m (measured 0.08-0.22)
    # 25 Hz (a Nyquist frequency below the 20 Hz cutoff) is too slow for the filter: refused
    with pytest.raises(RunRejected, match=r"every 40 ms \(25 Hz\): too slow for "
                                          r"learner.cutoff_hz = 20 Hz"):
        learner(robot, path).learn(keep(clean.run, k % 40 == 0), clean.reference, None, 0)


def test_drops_are_bridged_up_to_max_gap(robot, path, clean, clean_alpha) -> None:
    rng = np.random.default_rng(2)
    k = np.arange(clean.run.t.size)
    mask = (k % 2 == 0) & (rng.random(k.size) > 0.05)
    mask[0] = mask[-1] = True
    run = keep(clean.run, mask)
    with pytest.raises(RunRejected, match=r"gap in the run after t = .* about 1 sample\(s\) "
                                          r"missing \(period 2 ms, learner.max_gap 0 ms\)"):
        learner(robot, path).learn(run, clean.reference, None, 0)
    res = learner(robot, path, max_gap=0.02).learn(run, clean.reference, None, 0)
    assert _err(res.correction.alpha, clean_alpha) < 0.3  # N m (measured 0.08-0.22)
    # a gap longer than max_gap is refused, saying where
    t = clean.run.t
    long_gap = (k % 2 == 0) & ~((t > 0.3) & (t < 0.33))
    with pytest.raises(RunRejected, match=r"gap in the run after t = 0\.3000 s: next sample "
                                          r"30 ms later"):
        learner(robot, path, max_gap=0.02).learn(keep(clean.run, long_gap), clean.reference,
                                                 None, 0)


def test_known_torque_delay_is_compensated(robot, path, clean, clean_alpha) -> None:
    delay = 4e-3  # s: the measured effort at t is the torque applied at t - delay
    lag = round(delay / 1e-3)
    tau = np.vstack([np.repeat(clean.run.tau_m[:1], lag, 0), clean.run.tau_m[:-lag]])
    run = dataclasses.replace(clean.run, tau_m=tau)
    raw = learner(robot, path).learn(run, clean.reference, None, 0)
    comp = learner(robot, path, torque_delay=delay).learn(run, clean.reference, None, 0)
    e_raw, e_comp = _err(raw.correction.alpha, clean_alpha), _err(comp.correction.alpha,
                                                                  clean_alpha)
    assert e_comp < 1e-6 < e_raw
    assert e_raw > 0.1


def test_parameters_are_checked(robot, path) -> None:
    with pytest.raises(ValueError, match=r"learner.max_gap must be finite and >= 0"):
        learner(robot, path, max_gap=-1.0)
    with pytest.raises(ValueError, match=r"learner.torque_delay must be finite and >= 0"):
        learner(robot, path, torque_delay=float("nan"))
    with pytest.raises(ValueError, match=r"learner.period_tolerance must be in \(0, 0.5\)"):
        learner(robot, path, period_tolerance=0.7)


def test_drops_with_jitter_are_snapped_and_bridged(robot, path, clean, clean_alpha) -> None:
    rng = np.random.default_rng(4)
    k = np.arange(clean.run.t.size)
    mask = (k % 2 == 0) & (rng.random(k.size) > 0.05)
    mask[0] = mask[-1] = True
    t = clean.run.t + np.clip(rng.standard_normal(k.size) * 20e-6, -4e-4, 4e-4)
    res = learner(robot, path, max_gap=0.02, period_tolerance=0.2).learn(
        keep(clean.run, mask, t), clean.reference, None, 0)
    assert _err(res.correction.alpha, clean_alpha) < 0.3  # N m (measured 0.08-0.22)
