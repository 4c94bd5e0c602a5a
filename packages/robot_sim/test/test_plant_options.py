"""Plant options beyond the hybrid learner's parametric model: per-link mass scale, Stribeck
friction and position-dependent torque ripple (real MuJoCo)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robot_path.robot_model import load_robot
from robot_sim.controller import ControllerGains
from robot_sim.plant import MujocoPlant
from robot_sim.true_plant import (
    PlantMismatch,
    PlantMismatchError,
    joint_load,
    make_plant_xml,
    true_plant_model,
)

GAINS = ControllerGains.uniform(2, kp=400.0, kd=40.0)


def _masses(xml: str) -> dict[str, float]:
    m = mujoco.MjModel.from_xml_string(xml)
    return {m.body(b).name: float(m.body_mass[b]) for b in range(1, m.nbody)}


def test_link_mass_scale_scales_the_bodies_each_joint_moves():
    base = _masses(make_plant_xml("planar2", PlantMismatch()))
    scaled = _masses(make_plant_xml("planar2", PlantMismatch(link_mass_scale=[1.5, 1.2],
                                                             mass_scale=1.1)))
    assert scaled["link1"] == pytest.approx(1.1 * 1.5 * base["link1"], rel=1e-5)
    assert scaled["link2"] == pytest.approx(1.1 * 1.2 * base["link2"], rel=1e-5)
    # tool0 has no joint: it belongs to link2's joint
    assert scaled["tool0"] == pytest.approx(1.1 * 1.2 * base["tool0"], rel=1e-5)
    # the oracle's model has it too
    nominal = load_robot("planar2")
    true = true_plant_model("planar2", None, PlantMismatch(link_mass_scale=[1.5, 1.0]))
    q = np.array([0.3, 0.2])
    assert not np.allclose(true.rnea(q, 0 * q, 0 * q), nominal.rnea(q, 0 * q, 0 * q))


def test_ripple_and_stribeck_act_as_joint_loads_the_motor_must_overcome(ref_for):
    nominal = load_robot("planar2")
    options = dict(frictionloss=[0.5, 0.3], stribeck_static=[0.9, 0.5],
                   stribeck_velocity=[0.05, 0.05], ripple_amplitude=[0.4, 0.2],
                   ripple_period=[0.5, 0.7])
    load = joint_load(PlantMismatch(**options), 2)
    q = np.array([0.1, -0.3])
    np.testing.assert_allclose(load(q, np.zeros(2)), [0.4 * np.sin(2 * np.pi * 0.1 / 0.5),
                                                      0.2 * np.sin(2 * np.pi * -0.3 / 0.7)])
    stribeck = load(np.zeros(2), np.array([0.01, -0.2])) - load(np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(stribeck, [0.4 * np.exp(-0.04), -0.2 * np.exp(-16.0)])

    # Held at rest at q with the gravity feed-forward: the PD supplies the ripple, so the
    # applied (measured) torque is gravity + ripple once settled.
    t = np.arange(1501) * 1e-3
    qs = np.repeat(q[None], t.size, 0)
    ref = ref_for(nominal, t, qs, 0 * qs, 0 * qs)
    applied = {}
    for name, mm in (("plain", PlantMismatch()), ("ripple", PlantMismatch(
            ripple_amplitude=[0.4, 0.2], ripple_period=[0.5, 0.7]))):
        plant = MujocoPlant(make_plant_xml("planar2", mm), nominal.limits, GAINS,
                            load=joint_load(mm, 2))
        applied[name] = plant.run(ref, 0.0).tau_m[-1]
    # (to 2 %: the PD settles ripple / kp ~ 1e-3 rad away from q, which moves gravity and
    # ripple a little)
    np.testing.assert_allclose(applied["ripple"] - applied["plain"], load(q, np.zeros(2)),
                               rtol=0.02)


def test_stribeck_and_ripple_values_are_checked():
    with pytest.raises(PlantMismatchError, match="below the Coulomb level"):
        joint_load(PlantMismatch(frictionloss=[0.5, 0.3], stribeck_static=[0.4, 0.5]), 2)
    with pytest.raises(PlantMismatchError, match="ripple_period must be > 0"):
        joint_load(PlantMismatch(ripple_amplitude=[0.4, 0.0], ripple_period=[0.0, 1.0]), 2)
    with pytest.raises(PlantMismatchError, match=r"link_mass_scale\[1\] must be > 0"):
        PlantMismatch(link_mass_scale=[1.0, 0.0])


LOADED = PlantMismatch(frictionloss=[0.5, 0.3], stribeck_static=[0.9, 0.5],
                       stribeck_velocity=[0.05, 0.08], ripple_amplitude=[0.4, 0.2],
                       ripple_period=[0.5, 0.7])


@pytest.mark.parametrize("options", [
    dict(frictionloss=[0.5, 0.3], stribeck_static=[0.9, 0.0], stribeck_velocity=[0.05, 0.05],
         ripple_amplitude=[0.4, 0.0], ripple_period=[0.5, 0.7]),
    dict(ripple_amplitude=[0.4, 0.2], ripple_period=[0.5, 0.7]),  # no Stribeck term
])
def test_the_load_of_one_state_in_floats_is_the_vector_load(options):
    load = joint_load(PlantMismatch(**options), 2)
    at = load.at()
    rng = np.random.default_rng(4)
    states = [(np.zeros(2), np.zeros(2)), (np.array([-0.0, 0.3]), np.array([-0.0, 1e300])),
              (np.array([0.2, -0.1]), np.array([np.nan, -np.inf]))]
    states += [(rng.uniform(-4, 4, 2), rng.normal(0, 1, 2) * rng.choice([1e-3, 0.05, 1, 30], 2))
               for _ in range(2000)]
    # math.sin/exp against numpy's: the same bits where numpy's SIMD versions agree with libm
    # (here), within an ulp of each term elsewhere (NaN where the vector load gives NaN)
    atol = 2e-16 * (np.abs(load.ripple_amplitude) + np.abs(load.stribeck_excess)).max()
    for q, qd in states:
        with np.errstate(all="ignore"):
            expected = load(q, qd)
        np.testing.assert_allclose(at(q.tolist(), qd.tolist()), expected, rtol=0, atol=atol)


def _numpy_steps(plant: MujocoPlant, ex) -> tuple[np.ndarray, ...]:
    """The plant's control loop one numpy step at a time (module docstring of robot_sim.plant):
    measured state, commanded and applied torque per sample. The joint load is the plant's own
    (``load_at``; its values against the vector load are the test above)."""
    m, d = plant.mj_model, plant.mj_data
    kp, kd, hi = plant.gains.kp, plant.gains.kd, plant.limits.effort
    q_m, qd_m, tau_cmd, tau = [], [], [], []
    for k in range(ex.n_samples):
        qm, qdm = d.qpos + ex._nq[k], d.qvel + ex._nqd[k]
        u = ex.tau_ff[k] + kp * (ex.q_r[k] - qm) + kd * (ex.qd_r[k] - qdm)
        tau.append(np.minimum(np.maximum(u, -hi), hi))
        d.qfrc_applied[:] = tau[-1] - np.array(plant.load_at(d.qpos.tolist(), d.qvel.tolist()))
        q_m.append(qm)
        qd_m.append(qdm)
        tau_cmd.append(u)
        mujoco.mj_step(m, d)
    return np.array(q_m), np.array(qd_m), np.array(tau_cmd), np.array(tau)


def test_the_step_loop_gives_what_a_per_step_numpy_loop_gives_bit_for_bit(ref_for, quintic):
    from robot_sim.noise import MeasurementNoise
    nominal = load_robot("planar2")
    # a fast swing: the torque saturates on the way
    ref = ref_for(nominal, *quintic([0.6, 0.3], [1.8, -0.7], 0.3))
    noise = MeasurementNoise(q_std=1e-4, qd_std=1e-3, tau_std=0.05, seed=3)

    def plant() -> MujocoPlant:
        return MujocoPlant(make_plant_xml("planar2", LOADED), nominal.limits, GAINS, noise,
                           load=joint_load(LOADED, 2))
    expected_plant = plant()
    q_m, qd_m, tau_cmd, tau = _numpy_steps(expected_plant, expected_plant.start(ref))
    for steps in (None, 1, 37, 256, 300):  # advance()'s chunks, and across them
        p = plant()
        ex = p.start(ref)
        while not ex.done:
            ex.advance(steps)
        run = ex.result()
        np.testing.assert_array_equal(run.q_m, q_m)
        np.testing.assert_array_equal(run.qd_m, qd_m)
        np.testing.assert_array_equal(run.tau_cmd, tau_cmd)
        np.testing.assert_array_equal(ex.tau_applied, tau)
        np.testing.assert_array_equal(p.mj_data.qpos, expected_plant.mj_data.qpos)
    assert run.saturated.any() and not run.saturated.all()


def test_a_protective_stop_inside_a_chunk_is_the_stop_of_a_step_by_step_run(ref_for, quintic):
    from robot_sim.noise import MeasurementNoise
    from robot_sim.plant import CHUNK
    nominal = load_robot("planar2")
    ref = ref_for(nominal, *quintic([0.6, 0.3], [1.8, -0.7], 0.3))
    noise = MeasurementNoise(q_std=1e-4, qd_std=1e-3, tau_std=0.05, seed=3)
    runs = {}
    for steps in (1, None, 37):  # step by step; whole chunks; chunks cut by each advance
        plant = MujocoPlant(make_plant_xml("planar2", LOADED), nominal.limits, GAINS, noise,
                            load=joint_load(LOADED, 2), max_following_error=0.05)
        ex = plant.start(ref, 0.05)
        while not ex.done:
            ex.advance(steps)
        assert ex.aborted, "the fast swing trips the protective stop"
        runs[steps] = ex.result()
    stop = int(np.argmax(np.abs(runs[1].q_ref - runs[1].q_ref[-1]).max(axis=1) == 0))
    assert stop % CHUNK and stop % 37, f"the stop at sample {stop} falls on a chunk boundary"
    for steps in (None, 37):
        for f in ("t", "q_m", "qd_m", "tau_m", "tau_cmd", "q_ref"):
            np.testing.assert_array_equal(getattr(runs[steps], f), getattr(runs[1], f), f)


def test_a_diverged_state_is_a_plant_error_with_the_joint_load_too(ref_for):
    from robot_sim.plant import PlantError
    nominal = load_robot("planar2")
    t = np.arange(101) * 1e-3
    qs = np.repeat(np.array([[0.1, -0.3]]), t.size, 0)
    plant = MujocoPlant(make_plant_xml("planar2", LOADED), nominal.limits, GAINS,
                        load=joint_load(LOADED, 2))
    for bad in (np.inf, np.nan):
        ex = plant.start(ref_for(nominal, t, qs, 0 * qs, 0 * qs))
        plant.mj_data.qpos[1] = bad  # what a blown-up integration leaves
        with pytest.raises(PlantError, match="simulation diverged"):
            ex.advance(50)
        with pytest.raises(PlantError, match="diverged; start the reference again"):
            ex.advance(1)


def test_advance_refuses_a_negative_step_count_and_goes_on(ref_for, quintic):
    from robot_sim.plant import PlantError
    nominal = load_robot("planar2")
    plant = MujocoPlant(make_plant_xml("planar2", LOADED), nominal.limits, GAINS,
                        load=joint_load(LOADED, 2))
    ex = plant.start(ref_for(nominal, *quintic([0.6, 0.3], [0.8, 0.1], 0.2)))
    assert ex.advance(10) == range(0, 10)
    with pytest.raises(PlantError, match="max_steps must be >= 0, got -5"):
        ex.advance(-5)
    assert ex.advance(0) == range(10, 10)
    assert ex.advance(5) == range(10, 15)  # not marked as diverged
