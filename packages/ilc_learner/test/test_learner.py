"""The learner on runs synthesized from the planar2 model's own inverse dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ilc_learner.correction import CorrectionWeights, solve_correction
from ilc_learner.learner import ModelCorrectionLearner, RunRejected
from robot_path.measured_run import MeasuredRun
from robot_path.path import JointPath
from robot_path.path_correction import CorrectionError, PathCorrection

OFFSET = np.array([1.5, -0.8])  # N m


def offset(s: np.ndarray) -> np.ndarray:
    return np.tile(OFFSET, (s.size, 1))


def s_mismatch(s: np.ndarray) -> np.ndarray:
    """A mismatch that depends on the path position only, N m."""
    return np.column_stack([1.0 + 2.0 * np.sin(2 * np.pi * s), -0.5 + np.cos(np.pi * s)])


def learner(robot, path, g1=0.0, g2=0.0, g3=0.0, **kw) -> ModelCorrectionLearner:
    return ModelCorrectionLearner(robot, path, CorrectionWeights(g1, g2, g3), 20.0, 201, **kw)


def rows(run: MeasuredRun, keep: np.ndarray) -> MeasuredRun:
    return dataclasses.replace(run, t=run.t[keep], q_m=run.q_m[keep], qd_m=run.qd_m[keep],
                               tau_m=run.tau_m[keep])


def tv(x: np.ndarray) -> float:
    return float(np.abs(np.diff(x, axis=0)).sum())


@pytest.mark.parametrize(("pre", "post"), [(0.2, 0.2), (0.0, 0.0)])
def test_exact_model_learns_zero(robot, path, make_run, pre, post) -> None:
    """Nominal = plant, no noise: alpha below 1 % of the torque limits (measured <= 0.16 N m)."""
    sr = make_run(scale=4.0, pre=pre, post=post)
    res = learner(robot, path).learn(sr.run, sr.reference, None, 0)
    assert (np.abs(res.correction.alpha).max(axis=0) < 0.01 * robot.limits.effort).all()
    assert res.alpha_norm < 0.02 and res.dtau_norm < 0.02
    assert res.correction.joint_names == robot.joint_names and res.correction.iteration == 0
    np.testing.assert_allclose(res.correction.s, np.linspace(0, 1, 201))
    lo, hi = res.diagnostics.learned_s_range
    if pre > 0:
        assert lo == 0.0 and hi > 1.0 - 1e-5
    else:  # no samples at rest around the motion: the first/last 0.1 s are not learned
        assert 0.0 < lo < 0.1 and 0.9 < hi < 1.0


def test_torque_filtering_handles_acceleration_steps(robot, path, make_run) -> None:
    """Bang-bang-like law (steps of the path acceleration): filtering tau_m like q keeps alpha
    small (measured 0.27 N m), unfiltered torques leave the steps in dtau (measured 7.0 N m)."""
    def trapezoid(s: np.ndarray) -> np.ndarray:
        return np.minimum.reduce([3 * s, np.ones_like(s), 2 * (1 - s)])
    sr = make_run(scale=6.0, profile=trapezoid)
    consistent = learner(robot, path).learn(sr.run, sr.reference, None, 0)
    raw = learner(robot, path, filter_torque=False).learn(sr.run, sr.reference, None, 0)
    limit = np.abs(consistent.correction.alpha).max(axis=0) / robot.limits.effort
    assert (limit < 0.01).all()
    assert raw.alpha_norm > 10 * consistent.alpha_norm


def test_constant_offset_is_recovered(robot, path, make_run) -> None:
    w = dict(g1=0.1, g2=0.3, g3=20.0)
    exact = make_run(scale=4.0)
    planted = make_run(scale=4.0, mismatch=offset)
    base = learner(robot, path, **w).learn(exact.run, exact.reference, None, 0)
    res = learner(robot, path, **w).learn(planted.run, planted.reference, None, 0)
    expected = OFFSET / (1 + 0.1 + 0.3)  # g3 does not act on a constant
    # linear in tau: the planted offset adds exactly c / (1 + g1 + g2) to the exact-model alpha
    np.testing.assert_allclose(res.correction.alpha - base.correction.alpha,
                               np.tile(expected, (201, 1)), atol=1e-9)
    assert np.abs(res.correction.alpha - expected).max() < 0.1


def test_constant_offset_with_noise(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, mismatch=offset, q_noise=1e-5, tau_noise=0.2, seed=3)
    res = learner(robot, path, 0.1, 0.3, 20.0).learn(sr.run, sr.reference, None, 1)
    err = res.correction.alpha - OFFSET / 1.4
    assert np.abs(err).max() < 0.1          # measured 0.036 N m
    assert np.sqrt(np.mean(err**2)) < 0.04  # measured 0.017 N m


def test_different_durations_give_the_same_alpha(robot, path, make_run) -> None:
    """alpha lives on the path: a path-dependent mismatch gives the same alpha(s)."""
    w = CorrectionWeights(g3=20.0)
    slow, fast = make_run(scale=1.5, mismatch=s_mismatch), make_run(scale=8.0, mismatch=s_mismatch)
    assert slow.reference.duration > 2 * fast.reference.duration
    lrn = ModelCorrectionLearner(robot, path, w, 20.0, 201)
    a_slow = lrn.learn(slow.run, slow.reference, None, 0).correction.alpha
    a_fast = lrn.learn(fast.run, fast.reference, None, 0).correction.alpha
    ideal = solve_correction(s_mismatch(np.linspace(0, 1, 201)), None, w)
    assert np.abs(a_slow - a_fast).max() < 0.15  # measured 0.071 N m, mismatch spans 3 N m
    assert np.abs(a_slow - ideal).max() < 0.05 and np.abs(a_fast - ideal).max() < 0.15


def test_g3_smooths_noisy_mismatch(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, mismatch=s_mismatch, tau_noise=1.0, seed=1)
    rough = learner(robot, path, filter_torque=False).learn(sr.run, sr.reference, None, 0)
    smooth = learner(robot, path, g3=50.0, filter_torque=False).learn(sr.run, sr.reference,
                                                                       None, 0)
    assert tv(smooth.correction.alpha) < 0.3 * tv(rough.correction.alpha)
    ideal = s_mismatch(np.linspace(0, 1, 201))
    assert (np.abs(smooth.correction.alpha - ideal)[20:-20].max()
            < np.abs(rough.correction.alpha - ideal)[20:-20].max())


def test_g2_ties_to_previous_correction(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, mismatch=s_mismatch)
    prev = PathCorrection(np.linspace(0, 1, 51), np.full((51, 2), 3.0), robot.joint_names, 0)
    res = learner(robot, path, g2=1.0).learn(sr.run, sr.reference, prev, 1)
    dtau = res.diagnostics.dtau_grid
    alpha = res.correction.alpha
    assert alpha.shape == (201, 2)  # previous re-gridded from 51 to 201 points
    assert (alpha >= np.minimum(dtau, 3.0) - 1e-12).all()
    assert (alpha <= np.maximum(dtau, 3.0) + 1e-12).all()
    np.testing.assert_allclose(alpha, (dtau + 3.0) / 2.0, atol=1e-12)
    np.testing.assert_allclose(res.diagnostics.alpha_change_norm,
                               np.sqrt(np.mean((alpha - 3.0) ** 2)))


def test_g1_shrinks_toward_zero(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, mismatch=s_mismatch)
    plain = learner(robot, path).learn(sr.run, sr.reference, None, 0)
    shrunk = learner(robot, path, g1=1.0).learn(sr.run, sr.reference, None, 0)
    np.testing.assert_allclose(shrunk.correction.alpha, plain.correction.alpha / 2.0, atol=1e-12)
    assert shrunk.alpha_norm < plain.alpha_norm


def test_diagnostics(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, pre=0.2, post=0.2)
    res = learner(robot, path).learn(sr.run, sr.reference, None, 7)
    d = res.diagnostics
    in_ref = int(((sr.run.t >= 0) & (sr.run.t <= sr.reference.duration)).sum())
    assert d.samples_used == in_ref and d.iteration == 7 and d.empty_cells == 0
    assert d.sample_period_s == pytest.approx(1e-3)
    assert d.max_path_deviation_rad < 1e-8
    np.testing.assert_allclose(res.dtau_norm, np.sqrt(np.mean(d.dtau_grid**2)))


# ---------------------------------------------------------------- rejections


def _nan(run: MeasuredRun, field: str, k: int, j: int) -> MeasuredRun:
    arr = getattr(run, field).copy()
    arr[k, j] = np.nan
    return dataclasses.replace(run, **{field: arr})


@pytest.fixture(scope="module")
def base(make_run):
    return make_run(scale=4.0, pre=0.05, post=0.05)


def test_rejects_gap(robot, path, base) -> None:
    t = base.run.t
    k = int(np.flatnonzero(t >= 0.3)[0])
    keep = np.ones(t.size, bool)
    keep[k:k + 5] = False
    with pytest.raises(RunRejected, match=r"gap in the run after t = 0\.2990 s: next sample 6 ms "
                                          r"later, about 5 sample\(s\) missing"):
        learner(robot, path).learn(rows(base.run, keep), base.reference, None, 0)


def test_rejects_incomplete_run(robot, path, base) -> None:
    keep = base.run.t <= 0.6 * base.reference.duration
    last = base.run.t[keep][-1]
    pct = 100 * last / base.reference.duration
    with pytest.raises(RunRejected, match=rf"incomplete run: last sample at t = {last:.4f} s but "
                                          rf"the reference lasts {base.reference.duration:.4f} s "
                                          rf"\({pct:.1f} % covered\)"):
        learner(robot, path).learn(rows(base.run, keep), base.reference, None, 0)


def test_rejects_late_start(robot, path, base) -> None:
    keep = base.run.t >= 0.01 - 1e-9
    with pytest.raises(RunRejected, match=r"run starts at t = 0\.0100 s"):
        learner(robot, path).learn(rows(base.run, keep), base.reference, None, 0)


@pytest.mark.parametrize("field", ["q_m", "qd_m", "tau_m"])
def test_rejects_nan(robot, path, base, field) -> None:
    run = _nan(base.run, field, 321, 1)
    with pytest.raises(RunRejected, match=rf"run {field} of sample 321 \(t = 0\.2710 s\) joint "
                                          r"'joint2' is not finite \(nan\)"):
        learner(robot, path).learn(run, base.reference, None, 0)


def test_rejects_wrong_joint_names(robot, path, base) -> None:
    wrong = dataclasses.replace(base.run, joint_names=("joint1", "elbow"))
    with pytest.raises(RunRejected, match=r"run joint names \['joint1', 'elbow'\] do not match"):
        learner(robot, path).learn(wrong, base.reference, None, 0)
    swapped = dataclasses.replace(base.run, joint_names=("joint2", "joint1"))
    with pytest.raises(RunRejected, match="run joint order"):
        learner(robot, path).learn(swapped, base.reference, None, 0)


def test_rejects_bad_shapes_and_times(robot, path, base) -> None:
    lrn = learner(robot, path)
    with pytest.raises(RunRejected, match=r"run tau_m has shape \(\d+, 1\), expected"):
        lrn.learn(dataclasses.replace(base.run, tau_m=base.run.tau_m[:, :1]), base.reference,
                  None, 0)
    t = base.run.t.copy()
    t[100] = t[99]
    with pytest.raises(RunRejected, match="not strictly increasing at sample 100"):
        lrn.learn(dataclasses.replace(base.run, t=t), base.reference, None, 0)


def test_rejects_bad_reference(robot, path, base) -> None:
    lrn = learner(robot, path)
    pos = base.reference.positions.copy()
    pos[10, 0] = np.nan
    with pytest.raises(RunRejected, match="reference rejected: positions of point 10"):
        lrn.learn(base.run, dataclasses.replace(base.reference, positions=pos), None, 0)
    back = base.reference.positions.copy()
    back[200:260] = back[199]  # the reference stops, jumps back along the path, goes on
    back[260:300] = back[150]
    with pytest.raises(RunRejected, match="reference rejected: path coordinate decreases"):
        lrn.learn(base.run, dataclasses.replace(base.reference, positions=back), None, 0)
    other = JointPath(np.array([[0.0, 0.0], [0.6, -0.2], [1.2, 0.5]]), robot.joint_names)
    with pytest.raises(RunRejected, match="reference does not follow the learner's path"):
        learner(robot, other).learn(base.run, base.reference, None, 0)


def test_rejects_run_too_short_for_the_filter(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, pre=0.0, post=0.0)
    slow_filter = ModelCorrectionLearner(robot, path, CorrectionWeights(), 2.0, 201)
    with pytest.raises(RunRejected, match="run too short for the filter"):
        slow_filter.learn(sr.run, sr.reference, None, 0)


def test_rejects_previous_for_other_joints(robot, path, base) -> None:
    prev = PathCorrection.zero(("a", "b"), 11)
    with pytest.raises(CorrectionError, match="previous correction joints"):
        learner(robot, path).learn(base.run, base.reference, prev, 1)


def test_constructor_validation(robot, path) -> None:
    with pytest.raises(ValueError, match="path has 3 joints"):
        ModelCorrectionLearner(robot, JointPath(np.eye(3)), CorrectionWeights())
    with pytest.raises(ValueError, match="cutoff_hz must be a positive"):
        ModelCorrectionLearner(robot, path, CorrectionWeights(), -5.0)
    with pytest.raises(ValueError, match="number of points >= 2"):
        ModelCorrectionLearner(robot, path, CorrectionWeights(), 20.0, 1)
