"""True plant (robot_sim.true_plant): MJCF variant, oracle model, MuJoCo friction in motion."""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from robot_path.reference import JointReference
from robot_path.robot_model import load_robot, models_dir
from robot_sim.controller import ControllerGains
from robot_sim.plant import MujocoPlant
from robot_sim.true_plant import (
    PlantMismatch,
    PlantMismatchError,
    make_plant_xml,
    mismatch_from_dict,
    true_plant_model,
)

G = 9.81


def _rigid_mujoco(xml: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """MuJoCo model of ``xml`` with damping, frictionloss and joint limits switched off."""
    m = mujoco.MjModel.from_xml_string(xml)
    m.opt.disableflags |= int(
        mujoco.mjtDisableBit.mjDSBL_DAMPER
        | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
        | mujoco.mjtDisableBit.mjDSBL_LIMIT
    )
    return m, mujoco.MjData(m)


@pytest.mark.parametrize("robot", ["planar2", "ur5e"])
def test_pinocchio_rnea_on_true_plant_equals_mujoco_inverse(robot):
    n = load_robot(robot).dof
    mismatch = PlantMismatch(
        payload_mass=3.0,
        payload_com=[0.01, 0.02, 0.05],
        payload_inertia=[0.01, 0.012, 0.008],
        damping=np.full(n, 2.0),
        frictionloss=np.full(n, 1.5),
        armature=np.linspace(0.05, 0.3, n),
        mass_scale=1.05,
    )
    xml = make_plant_xml(robot, mismatch)
    true = true_plant_model(robot, None, mismatch)
    nominal = load_robot(robot)
    m, d = _rigid_mujoco(xml)
    rng = np.random.default_rng(1)
    err = gap = 0.0
    for _ in range(40):
        q = rng.uniform(-2.5, 2.5, n)
        qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        err = max(err, np.abs(true.rnea(q, qd, qdd) - d.qfrc_inverse).max())
        gap = max(gap, np.abs(nominal.rnea(q, qd, qdd) - d.qfrc_inverse).max())
    assert err < 1e-9
    assert gap > 1.0  # the mismatch is real: the nominal model is far off
    np.testing.assert_array_equal(true.coulomb, mismatch.frictionloss)
    np.testing.assert_array_equal(true.viscous, mismatch.damping)
    np.testing.assert_allclose(m.dof_armature, mismatch.armature)
    np.testing.assert_allclose(m.dof_damping, mismatch.damping)
    np.testing.assert_allclose(m.dof_frictionloss, mismatch.frictionloss)


def test_payload_mass_scale_and_armature_have_their_physical_effect():
    nominal = load_robot("planar2")
    zero, v0 = np.zeros(2), np.zeros(2)
    g_nom = nominal.rnea(zero, v0, v0)
    # payload of 2 kg, COM 0.05 m beyond tool0 along link2: extra gravity torque m g lever
    payload = true_plant_model(
        "planar2", None, PlantMismatch(payload_mass=2.0, payload_com=[0.05, 0, 0])
    )
    dg = np.abs(payload.rnea(zero, v0, v0) - g_nom)
    np.testing.assert_allclose(dg, 2.0 * G * np.array([0.9 + 0.05, 0.4 + 0.05]), rtol=1e-5)
    # every link 5 % heavier: gravity torque 5 % larger
    heavy = true_plant_model("planar2", None, PlantMismatch(mass_scale=1.05))
    q = np.array([0.4, -0.7])
    np.testing.assert_allclose(heavy.rnea(q, v0, v0), 1.05 * nominal.rnea(q, v0, v0), rtol=1e-5)
    # armature adds to the diagonal of the mass matrix only
    arm = true_plant_model("planar2", None, PlantMismatch(armature=[0.2, 0.1]))
    dm = pin.crba(arm.model, arm.data, q) - pin.crba(nominal.model, nominal.data, q)
    np.testing.assert_allclose(np.triu(dm), np.diag([0.2, 0.1]), atol=1e-5)


def test_user_mjcf_path_and_mismatch_errors(tmp_path):
    user = tmp_path / "arm.xml"
    shutil.copy(models_dir() / "planar2" / "planar2.xml", user)
    shutil.copy(models_dir() / "planar2" / "limits.yaml", tmp_path / "limits.yaml")
    model = true_plant_model(str(user), None, PlantMismatch(payload_mass=1.0))
    assert model.joint_names == ("joint1", "joint2")
    with pytest.raises(PlantMismatchError, match="damping has 3 entries but the robot has 2"):
        make_plant_xml("planar2", PlantMismatch(damping=[1.0, 1.0, 1.0]))
    with pytest.raises(PlantMismatchError, match=r"payload body 'gripper' is not in planar2\.xml"):
        make_plant_xml("planar2", PlantMismatch(payload_mass=1.0, payload_body="gripper"))
    bad = {
        r"damping\[1\] must be >= 0": dict(damping=[0.1, -0.2]),
        r"payload_com\[2\] is not finite": dict(payload_com=[0.0, 0.0, np.nan]),
        "payload_com has 2 entries, expected 3": dict(payload_com=[0.0, 0.0]),
        "payload_mass must be finite and >= 0": dict(payload_mass=-1.0),
        "mass_scale must be finite and > 0": dict(mass_scale=0.0),
        "triangle inequality": dict(payload_mass=1.0, payload_inertia=[0.01, 0.01, 0.05]),
        "different sizes": dict(damping=[0.1, 0.1], armature=[0.1, 0.1, 0.1]),
        r"frictionloss\[0\] is not finite": dict(frictionloss=[np.inf, 0.0]),
    }
    for message, kwargs in bad.items():
        with pytest.raises(PlantMismatchError, match=message):
            PlantMismatch(**kwargs)


def test_mismatch_from_dict():
    names = ("joint1", "joint2")
    m = mismatch_from_dict(
        {
            "payload_mass": 1.5,
            "damping": 0.3,
            "frictionloss": [1.0, 0.5],
            "armature": {"joint2": 0.1},
        },
        names,
    )
    np.testing.assert_array_equal(m.damping, [0.3, 0.3])
    np.testing.assert_array_equal(m.frictionloss, [1.0, 0.5])
    np.testing.assert_array_equal(m.armature, [0.0, 0.1])
    assert m.payload_mass == 1.5
    with pytest.raises(PlantMismatchError, match="unknown plant mismatch keys"):
        mismatch_from_dict({"payload": 1.0}, names)
    with pytest.raises(PlantMismatchError, match=r"names joints \['elbow'\]"):
        mismatch_from_dict({"damping": {"elbow": 1.0}}, names)


def test_model_friction_matches_mujoco_friction_in_motion():
    """The plant's actual friction vs. the oracle's ``coulomb * sign(qd) + viscous * qd``.

    The friction the plant applied at sample k is what the torque did beyond the rigid body:
    ``r_k = tau_k - rnea(q_k, qd_k, a_k)`` with ``a_k = (qd_(k+1) - qd_k) / dt``. In motion
    MuJoCo's frictionloss constraint sits at its bound (exactly Coulomb) and the implicit damping
    acts with qd_(k+1), so ``r_k - model_k = damping * dt * a_k``; near zero velocity the
    frictionloss is a regularized stiction and the Coulomb law with sign(qd) is off by up to 2 f.
    """
    damping, friction = np.array([0.8, 0.5]), np.array([1.5, 0.8])
    mismatch = PlantMismatch(
        payload_mass=1.0, damping=damping, frictionloss=friction, armature=[0.05, 0.03]
    )
    xml = make_plant_xml("planar2", mismatch)
    true = true_plant_model("planar2", None, mismatch)
    duration, dt = 4.0, 0.001
    t = np.arange(round(duration / dt) + 1) * dt
    s = t / duration
    # out and back on both joints (velocity reversals mid-motion), rest to rest
    p = np.sin(np.pi * s) ** 2 * np.sin(2 * np.pi * s)
    dp = (
        np.pi * np.sin(2 * np.pi * s) * np.sin(2 * np.pi * s)
        + np.sin(np.pi * s) ** 2 * 2 * np.pi * np.cos(2 * np.pi * s)
    ) / duration
    ddp = np.gradient(dp, t)
    amp = np.array([0.6, 0.8])
    q, qd, qdd = 0.9 + p[:, None] * amp, dp[:, None] * amp, ddp[:, None] * amp
    qd[-1] = 0.0
    ref = JointReference(true.joint_names, t, q, qd, qdd, effort=true.inverse_dynamics(q, qd, qdd))
    plant = MujocoPlant(xml, true.limits, ControllerGains.uniform(2, 400.0, 40.0))
    ex = plant.start(ref, settle_time=0.2)
    d = plant.mj_data
    efc = []
    while not ex.done:
        ex.step()  # after mj_step the efc arrays belong to the pre-step state (sample k)
        rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
        f = np.zeros(2)
        f[d.efc_id[rows]] = d.efc_force[rows]
        efc.append(f)
    run = ex.result()
    assert not run.saturated.any()
    assert np.abs(run.q_ref - run.q_m).max() < 1e-3
    v, a = run.qd_m[:-1], np.diff(run.qd_m, axis=0) / dt
    residual = run.tau_m[:-1] - true.rnea(run.q_m[:-1], v, a)
    model = true.friction(v)
    efc = np.array(efc)[:-1]
    moving = np.abs(v) > 0.05
    assert moving.mean() > 0.8
    # frictionloss in motion: exactly -f sign(qd) (the constraint force is at its bound)
    np.testing.assert_allclose(efc[moving], (-friction * np.sign(v))[moving], atol=1e-9)
    # the rest is the implicit damping -b qd(t + dt)
    np.testing.assert_allclose((residual - model)[moving], (damping * dt * a)[moving], atol=1e-9)
    assert np.abs(residual - model)[moving].max() < 0.01 * friction.max()
    # at velocity reversals and at rest the sign law is wrong by up to 2 f (stiction)
    still = ~moving
    assert (np.abs(residual - model)[still] > friction[np.nonzero(still)[1]]).any()
    assert (np.abs(residual - model) <= 2 * friction + 0.01).all()
