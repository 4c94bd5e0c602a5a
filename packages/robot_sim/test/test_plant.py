"""MujocoPlant: tracking, saturation, sample pairing, noise, step API and reference rejection."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from robot_path.reference import JointReference, ReferenceError
from robot_sim.controller import ControllerGains
from robot_sim.noise import MeasurementNoise, NoiseError
from robot_sim.plant import MujocoPlant, PlantError

Q0 = np.array([0.6, 0.3])
Q1 = np.array([1.2, -0.3])


def test_exact_feedforward_tracks_to_discretization_error(
    make_plant, rigid_plant_model, quintic, ref_for
):
    _, model = rigid_plant_model
    motion = quintic(Q0, Q1, 1.0)
    plant = make_plant()
    run = plant.run(ref_for(model, *motion))
    run_no_ff = plant.run(ref_for(model, *motion, effort=np.zeros_like(motion[1])))
    err = np.abs(run.q_ref - run.q_m).max()
    err_no_ff = np.abs(run_no_ff.q_ref - run_no_ff.q_m).max()
    assert not run.saturated.any()
    # Only the discretization remains: ZOH torque + semi-implicit Euler lead the continuous motion
    # by about dt/2 * qd (rad) without feedback; the PD loop shrinks that further.
    assert err < 0.5 * plant.dt * np.abs(motion[2]).max()
    assert err < 1e-2 * err_no_ff
    assert run.t[-1] == pytest.approx(1.0 + 0.2)
    assert np.allclose(run.t[1:] - run.t[:-1], 0.001)
    np.testing.assert_allclose(run.q_m[-1], Q1, atol=1e-4)


def test_saturation_flags_and_applied_torque_at_the_limit(
    make_plant, rigid_plant_model, quintic, ref_for
):
    _, model = rigid_plant_model
    motion = quintic(Q0, Q1, 1.0)
    effort = model.inverse_dynamics(*motion[1:])
    effort[300:400, 0] += 5.0 * model.limits.effort[0]  # joint1 commanded far beyond its limit
    run = make_plant().run(ref_for(model, *motion, effort=effort))
    lim = model.limits.effort
    over = np.abs(run.tau_cmd) > lim
    assert over[300:350, 0].all() and over[:300].sum() == 0
    np.testing.assert_array_equal(run.saturated, over.any(axis=1))
    np.testing.assert_array_equal(run.tau_m[over], (np.sign(run.tau_cmd) * lim)[over])
    np.testing.assert_array_equal(run.tau_m[~over], run.tau_cmd[~over])
    assert np.abs(run.tau_m[:, 0]).max() == lim[0]


def test_sample_pairs_state_with_the_torque_applied_after_it(
    make_plant, rigid_plant_model, quintic, ref_for
):
    """tau_m[k] == mj_inverse(q_k, qd_k, (qd_(k+1) - qd_k) / dt) on a noise-free rigid plant."""
    _, model = rigid_plant_model
    plant = make_plant()
    run = plant.run(ref_for(model, *quintic(Q0, Q1, 0.5)), settle_time=0.0)
    m = plant.mj_model
    d = mujoco.MjData(m)
    qdd = np.diff(run.qd_m, axis=0) / plant.dt
    tau_inv = np.empty_like(qdd)
    for k in range(qdd.shape[0]):
        d.qpos[:], d.qvel[:], d.qacc[:] = run.q_m[k], run.qd_m[k], qdd[k]
        mujoco.mj_inverse(m, d)
        tau_inv[k] = d.qfrc_inverse
    paired = np.abs(tau_inv - run.tau_m[:-1]).max()
    shifted = np.abs(tau_inv[1:] - run.tau_m[:-2]).max()  # pairing with the previous torque
    assert paired < 1e-8
    assert shifted > 1e3 * paired
    # and pinocchio's rnea on the same true-plant XML agrees (incl. payload and armature)
    np.testing.assert_allclose(
        model.rnea(run.q_m[:-1], run.qd_m[:-1], qdd), run.tau_m[:-1], atol=1e-8
    )


def test_noise_is_seeded_and_has_the_configured_size(
    make_plant, rigid_plant_model, quintic, ref_for
):
    _, model = rigid_plant_model
    ref = ref_for(model, *quintic(Q0, Q1, 0.5))
    noise = MeasurementNoise(q_std=1e-4, qd_std=1e-3, tau_std=0.05, seed=7)
    a, b = make_plant(noise).run(ref), make_plant(noise).run(ref)
    c = make_plant(dataclasses.replace(noise, seed=8)).run(ref)
    clean = make_plant().run(ref)
    for key in ("q_m", "qd_m", "tau_m", "tau_cmd"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
        assert not np.array_equal(getattr(a, key), getattr(c, key))
    # measured tau = applied + noise: residual against the saturation of tau_cmd is the noise
    plant = make_plant(noise)
    ex = plant.start(ref)
    ex.advance()
    run = ex.result()
    tau_noise = run.tau_m - ex.tau_applied
    assert np.std(tau_noise) == pytest.approx(0.05, rel=0.1)
    assert np.abs(np.mean(tau_noise)) < 0.01
    # the noisy measurement feeds the PD law: tracking differs but stays close
    assert 0 < np.abs(a.q_m - clean.q_m).max() < 5e-3


def test_step_api_equals_run(make_plant, rigid_plant_model, quintic, ref_for):
    _, model = rigid_plant_model
    ref = ref_for(model, *quintic(Q0, Q1, 0.3))
    noise = MeasurementNoise(q_std=1e-4, qd_std=1e-3, tau_std=0.05, seed=3)
    offline = make_plant(noise).run(ref)
    plant = make_plant(noise)
    ex = plant.start(ref)
    samples = []
    while not ex.done and len(samples) < 10:
        samples.append(ex.step())
    assert list(ex.advance(25)) == list(range(10, 35))
    samples += [ex.sample(k) for k in range(10, 35)]
    while not ex.done:
        samples.append(ex.step())
    assert len(samples) == offline.t.size
    np.testing.assert_array_equal([s.t for s in samples], offline.t)
    for key in ("q_m", "qd_m", "tau_m", "tau_cmd", "q_ref"):
        np.testing.assert_array_equal(
            np.array([getattr(s, key) for s in samples]), getattr(offline, key)
        )
    np.testing.assert_array_equal([s.saturated for s in samples], offline.saturated)
    with pytest.raises(PlantError, match="executed completely"):
        ex.step()
    plant.start(ref)
    with pytest.raises(PlantError, match="another reference"):
        ex.advance()


def _bad_references(model, quintic, ref_for):
    t, q, qd, qdd = quintic(Q0, Q1, 0.3, dt=0.01)
    good = ref_for(model, t, q, qd, qdd)
    nan_q = q.copy()
    nan_q[5, 1] = np.nan
    t_bad = t.copy()
    t_bad[7] = t_bad[6]
    out = q.copy()
    out[10, 0] = 4.0
    return {
        "not finite": dataclasses.replace(good, positions=nan_q),
        "joint names": dataclasses.replace(good, joint_names=("joint1", "elbow")),
        "joint order": dataclasses.replace(good, joint_names=("joint2", "joint1")),
        r"effort has shape \(31, 1\)": dataclasses.replace(good, effort=good.effort[:, :1]),
        r"velocities has shape \(30, 2\)": dataclasses.replace(good, velocities=qd[:-1]),
        "not strictly increasing at point 7": dataclasses.replace(good, t=t_bad),
        "outside the limits": dataclasses.replace(good, positions=out),
        "not at rest": dataclasses.replace(good, velocities=qd + 0.1),
    }


@pytest.mark.parametrize(
    "message",
    [
        "not finite",
        "joint names",
        "joint order",
        r"effort has shape \(31, 1\)",
        r"velocities has shape \(30, 2\)",
        "not strictly increasing at point 7",
        "outside the limits",
        "not at rest",
    ],
)
def test_bad_reference_is_rejected_before_simulating(
    make_plant, rigid_plant_model, message, quintic, ref_for
):
    _, model = rigid_plant_model
    plant = make_plant()
    q_before = np.array([0.1, -0.2])
    plant.reset(q_before)
    with pytest.raises(ReferenceError, match=message):
        plant.run(_bad_references(model, quintic, ref_for)[message])
    assert plant.mj_data.time == 0.0
    np.testing.assert_array_equal(plant.mj_data.qpos, q_before)


def test_plant_construction_errors(rigid_plant_model):
    xml, model = rigid_plant_model
    with pytest.raises(PlantError, match="gains have 3 entries"):
        MujocoPlant(xml, model.limits, ControllerGains.uniform(3, 1.0, 1.0))
    with pytest.raises(PlantError, match="dt must be finite and > 0"):
        MujocoPlant(xml, model.limits, ControllerGains.uniform(2, 1.0, 1.0), dt=0.0)
    with pytest.raises(PlantError, match="cannot load"):
        MujocoPlant("<mujoco><bad", model.limits, ControllerGains.uniform(2, 1.0, 1.0))
    swapped = dataclasses.replace(model.limits, names=("joint2", "joint1"))
    with pytest.raises(PlantError, match="differ from the limits' joints"):
        MujocoPlant(xml, swapped, ControllerGains.uniform(2, 1.0, 1.0))
    with pytest.raises(NoiseError, match="tau_std has 3 entries"):
        MujocoPlant(
            xml,
            model.limits,
            ControllerGains.uniform(2, 1.0, 1.0),
            MeasurementNoise(tau_std=[0.1, 0.1, 0.1]),
        )


def test_reference_points_are_interpolated_and_held(
    make_plant, rigid_plant_model, quintic, ref_for
):
    """Sparse points (50 ms) are quintic-interpolated; after the last one the plant holds it."""
    _, model = rigid_plant_model
    t, q, qd, qdd = quintic(Q0, Q1, 1.0, dt=0.05)
    ref = JointReference(model.joint_names, t, q, qd, qdd,
                         effort=model.inverse_dynamics(q, qd, qdd))
    run = make_plant().run(ref, settle_time=0.3)
    _, q_dense, _, _ = quintic(Q0, Q1, 1.0, dt=0.001)
    # quintic interpolation of a quintic polynomial is exact
    np.testing.assert_allclose(run.q_ref[: q_dense.shape[0]], q_dense, atol=1e-12)
    np.testing.assert_array_equal(run.q_ref[run.t > 1.0], np.broadcast_to(Q1, (300, 2)))
    assert np.abs(run.q_m[-1] - Q1).max() < 1e-4
