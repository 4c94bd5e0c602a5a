"""The joint_states sensing effects on a real MuJoCo execution (planar2), one by one, and the
protective stop (issue 10, item 5)."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.stamps import from_ns, to_ns
from robot_sim.noise import MeasurementNoise
from robot_sim.plant import MujocoPlant
from robot_sim.sensing import Sensing, SensingError, SensorStream

DT = 1e-3


@pytest.fixture(scope="module")
def executed(rigid_plant_model, quintic, ref_for):
    """A finished execution of a 0.6 s quintic with measurement noise."""
    xml, model = rigid_plant_model
    from robot_sim.controller import ControllerGains

    plant = MujocoPlant(xml, model.limits, ControllerGains.uniform(2, 400.0, 40.0),
                        MeasurementNoise(1e-5, 1e-3, 0.05, 3))
    t, q, qd, qdd = quintic([0.0, 0.0], [0.8, -0.5], 0.6)
    ex = plant.start(ref_for(model, t, q, qd, qdd), 0.2)
    ex.advance()
    return ex


def stream(ex, seed: int = 5, **kw) -> SensorStream:
    return SensorStream(Sensing(**kw), DT, ex.n_samples, 2, seed)


def test_off_reports_exactly_what_the_plant_measured(executed) -> None:
    """... stamped with the plant's times in whole nanoseconds (as a message holds them)."""
    run = stream(executed).run(executed)
    ref = executed.result()
    np.testing.assert_array_equal(run.t, from_ns(to_ns(ref.t)))
    assert np.abs(run.t - ref.t).max() <= 1e-15
    np.testing.assert_array_equal(run.q_m, ref.q_m)
    np.testing.assert_array_equal(run.qd_m, ref.qd_m)
    np.testing.assert_array_equal(run.tau_m, ref.tau_m)


def test_rate_decimates(executed) -> None:
    run = stream(executed, rate_hz=250.0).run(executed)
    np.testing.assert_allclose(np.diff(run.t), 4e-3, atol=1e-12)
    np.testing.assert_array_equal(run.q_m, executed.q_m[::4])
    with pytest.raises(SensingError, match=r"joint_states_rate_hz = 300 Hz must divide"):
        stream(executed, rate_hz=300.0)


def test_stamp_jitter(executed) -> None:
    run = stream(executed, stamp_jitter_std=2e-5).run(executed)
    dev = run.t - executed.t
    assert 1.5e-5 < dev.std() < 2.5e-5
    assert np.abs(dev).max() <= 0.4 * DT + 1e-15  # clipped: stamps stay in order
    assert (np.diff(run.t) > 0).all()
    np.testing.assert_array_equal(run.q_m, executed.q_m)  # only the stamps move


def test_drop_rate_and_reproducibility(executed) -> None:
    a = stream(executed, drop_rate=0.1).run(executed)
    b = stream(executed, drop_rate=0.1).run(executed)
    c = stream(executed, seed=6, drop_rate=0.1).run(executed)
    lost = 1 - a.t.size / executed.n_samples
    assert 0.07 < lost < 0.13
    np.testing.assert_array_equal(a.t, b.t)
    assert a.t.size != c.t.size or not np.array_equal(a.t, c.t)
    with pytest.raises(SensingError, match=r"sim.drop_rate must be in \[0, 1\)"):
        Sensing(drop_rate=1.0)


def test_torque_delay_scale_bias(executed) -> None:
    run = stream(executed, torque_delay=3e-3, torque_scale_error=[0.02, -0.03],
                 torque_bias=[0.5, -0.2]).run(executed)
    applied, noise = executed.tau_applied, executed.tau_noise
    k = np.arange(executed.n_samples)
    lagged = applied[np.maximum(k - 3, 0)]
    expected = np.array([1.02, 0.97]) * lagged + np.array([0.5, -0.2]) + noise
    np.testing.assert_allclose(run.tau_m, expected, rtol=0, atol=1e-12)
    with pytest.raises(SensingError, match=r"sim.torque_bias has 3 values, the robot has 2"):
        stream(executed, torque_bias=[0.1, 0.2, 0.3])


def test_encoder_resolution(executed) -> None:
    res = 1e-3
    run = stream(executed, encoder_resolution=res).run(executed)
    steps = run.q_m / res
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.abs(run.q_m - executed.q_m).max() <= 0.5 * res + 1e-12


def test_node_batches_equal_the_offline_stream(executed) -> None:
    """The node publishes batch by batch (rows of new samples): same samples as the whole run."""
    kw = dict(rate_hz=500.0, stamp_jitter_std=2e-5, drop_rate=0.05, torque_delay=2e-3,
              torque_bias=[0.1], encoder_resolution=2e-5)
    whole = stream(executed, **kw).run(executed)
    s = stream(executed, **kw)
    parts = [s.rows(executed, range(k, min(k + 50, executed.n_samples)))
             for k in range(0, executed.n_samples, 50)]
    for i, arr in enumerate((whole.t, whole.q_m, whole.qd_m, whole.tau_m)):
        np.testing.assert_array_equal(np.concatenate([p[i] for p in parts]), arr)


def test_protective_stop(rigid_plant_model, quintic, ref_for) -> None:
    xml, model = rigid_plant_model
    from robot_sim.controller import ControllerGains

    t, q, qd, qdd = quintic([0.0, 0.0], [1.2, -0.8], 0.5)
    effort = 0.5 * model.inverse_dynamics(q, qd, qdd)  # half the feed-forward: it lags
    ref = ref_for(model, t, q, qd, qdd, effort=effort)
    gains = ControllerGains.uniform(2, 400.0, 40.0)
    free = MujocoPlant(xml, model.limits, gains).run(ref, 0.2)
    worst = np.abs(free.q_ref - free.q_m).max()
    assert worst > 0.05
    plant = MujocoPlant(xml, model.limits, gains, max_following_error=0.05)
    ex = plant.start(ref, 0.2)
    ex.advance()
    assert ex.aborted and ex.done
    assert "protective stop at t = " in ex.abort_reason
    assert "exceeds controller.max_following_error = 0.05 rad" in ex.abort_reason
    run = ex.result()
    k_stop = run.t.size - 1 - round(0.2 / DT)  # the record ends 0.2 s after the trigger
    assert run.t.size < free.t.size and run.t[k_stop] < ref.duration
    assert np.abs(run.q_ref[k_stop - 1] - run.q_m[k_stop - 1]).max() <= 0.05
    assert abs(run.t[-1] - run.t[k_stop] - 0.2) < 1e-9
    # being brought to rest at the position where it stopped (PD on a held reference)
    speed = np.linalg.norm(run.qd_m, axis=1)
    assert speed[-20:].max() < speed[k_stop] / 3
    np.testing.assert_allclose(run.q_ref[k_stop:], np.tile(run.q_ref[k_stop], (201, 1)))
    # off by default: the same reference runs to its end
    assert free.t[-1] >= ref.duration
