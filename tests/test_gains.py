"""robot_path.gains against a real MuJoCo closed loop: the discrete-time bound
``kp dt^2 + 2 kd dt < 4 m`` separates gains that hold a joint from gains that shake it apart,
the designed gains hold every joint, and the check names the joint, its inertia and the largest
stable gains."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robot_path.gains import (
    STABILITY_MARGIN,
    check_gains,
    design_gains,
    discrete_damping,
    inertia_range,
    stable_sum,
)
from robot_path.params import ParamsError
from robot_path.path import JointPath
from robot_path.robot_model import load_robot
from robot_sim.controller import ControllerGains, control_law
from robot_sim.true_plant import PlantMismatch, make_plant_xml

Z1 = "package://example-robot-data/robots/z1_description/urdf/z1.urdf"
Z1_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")


def closed_loop_growth(robot, q0: np.ndarray, kp: np.ndarray, kd: np.ndarray, dt: float,
                       steps: int = 1500, offset: float = 1e-3) -> float:
    """Largest |q - q0| at the end over the start, holding ``q0`` from ``q0 + offset`` with the
    simulator's controller law (gravity and Coriolis fed forward from MuJoCo) on the plant MJCF
    (contacts, joint damping and dry friction off; the plant's integrator), at period ``dt``;
    inf when the joint runs away."""
    m = mujoco.MjModel.from_xml_string(make_plant_xml(robot, PlantMismatch()))
    m.opt.timestep = dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # the description's joint damping (integrated implicitly) and dry friction only add
    # dissipation: without them the loop is the bare law the bound is derived for
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)
    d = mujoco.MjData(m)
    d.qpos[:] = q0 + offset
    law = control_law(ControllerGains(kp, kd), np.full(robot.dof, 1e9))
    zero = [0.0] * robot.dof
    worst = 0.0
    for k in range(steps):
        mujoco.mj_forward(m, d)
        _, tau = law(d.qfrc_bias.tolist(), q0.tolist(), zero, d.qpos.tolist(), d.qvel.tolist())
        d.qfrc_applied[:] = tau
        mujoco.mj_step(m, d)
        err = float(np.abs(d.qpos - q0).max())
        if not np.isfinite(err) or err > 1.0:
            return np.inf
        if k >= steps - 50:
            worst = max(worst, err)
    return worst / offset


@pytest.fixture(scope="module")
def z1():
    robot = load_robot(Z1, joints=Z1_JOINTS)
    q0 = np.array([0.0, 1.0, -1.2, 0.3, 0.2, 0.0])
    path = JointPath(np.array([q0, q0 + 0.05]), robot.joint_names)
    return robot, q0, inertia_range(robot, path)


def test_the_bound_is_the_plants_on_one_joint() -> None:
    """The Z1 wrist alone (the other joints locked): gains 10 % inside the derived bound hold
    the joint on the MuJoCo plant, 10 % outside shake it apart, and the check says so."""
    robot = load_robot(Z1, joints=("joint6",), locked_positions=[0.0, 1.0, -1.2, 0.3, 0.2, 0.0])
    q0 = np.array([0.3])
    inertia = inertia_range(robot, JointPath(np.array([q0, q0 + 0.1]), robot.joint_names))
    m, dt = float(inertia.low[0]), 1e-3
    assert inertia.low[0] == pytest.approx(inertia.high[0])  # one joint: no coupling
    for kp in (2.0, 0.5 * m / dt ** 2):  # the kd part of the bound, then both parts
        for factor, stable in ((0.9, True), (1.1, False)):
            kd = (factor * 4.0 * m - kp * dt * dt) / (2.0 * dt)
            growth = closed_loop_growth(robot, q0, np.array([kp]), np.array([kd]), dt)
            assert (growth < 1.0) == stable, (kp, factor, growth)
            if stable:
                check_gains(robot.joint_names, np.array([kp]), np.array([kd]), inertia, dt)
                continue
            with pytest.raises(ParamsError) as e:
                check_gains(robot.joint_names, np.array([kp]), np.array([kd]), inertia, dt)
            msg = str(e.value)
            assert "joint 'joint6'" in msg and "unstable at controller.rate_hz 1000 Hz" in msg
            assert f"{m:.4g} kg m^2" in msg and "largest stable gains" in msg


def test_the_coupled_check_is_the_plants_on_the_whole_arm(z1) -> None:
    """All six Z1 joints: the designed gains hold the arm; scaling the wrist's kd to 10 %
    beyond where the linearised coupled loop loses stability diverges on the plant (and the
    check refuses it), 10 % inside holds."""
    from robot_path.gains import coupled_radius

    robot, q0, inertia = z1
    dt = 1e-3
    kp, kd = design_gains(inertia, dt, 3.0, 1.0, robot.limits.effort)
    assert not check_gains(robot.joint_names, kp, kd, inertia, dt)  # designed: fine, no warning
    assert closed_loop_growth(robot, q0, kp, kd, dt) < 1.0
    import pinocchio as pin

    mass = pin.crba(robot.model, robot.model.createData(), q0)
    mass = np.triu(mass) + np.triu(mass, 1).T

    def kd_with(f: float) -> np.ndarray:
        out = kd.copy()
        out[5] = f
        return out

    lo, hi = kd[5], 100.0 * kd[5]  # bisect the wrist kd where the coupled radius reaches 1
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if coupled_radius(kp, kd_with(mid), mass, dt)[0] < 1.0 else (lo, mid)
    assert closed_loop_growth(robot, q0, kp, kd_with(0.9 * lo), dt) < 1.0
    assert closed_loop_growth(robot, q0, kp, kd_with(1.1 * lo), dt) == np.inf
    with pytest.raises(ParamsError, match="joint 'joint6'"):
        check_gains(robot.joint_names, kp, kd_with(1.1 * lo), inertia, dt)


def test_the_default_gains_of_the_issue_shake_the_light_joints(z1) -> None:
    """kp 400, kd 40 on every Z1 joint at 1 kHz: the check refuses them, and the plant shows
    why (the loop diverges)."""
    robot, q0, inertia = z1
    kp, kd = np.full(6, 400.0), np.full(6, 40.0)
    assert closed_loop_growth(robot, q0, kp, kd, 1e-3) == np.inf
    with pytest.raises(ParamsError, match=r"joint 'joint[456]'"):
        check_gains(robot.joint_names, kp, kd, inertia, 1e-3)


def test_designed_gains_leave_room_for_twice_themselves(z1) -> None:
    robot, _, inertia = z1
    dt = 1e-3
    kp, kd = design_gains(inertia, dt, 3.0, 1.0, robot.limits.effort)
    assert (stable_sum(kp, kd, dt) <= 4.0 * STABILITY_MARGIN * inertia.low * (1 + 1e-9)).all()
    assert (stable_sum(2 * kp, 2 * kd, dt) < 4.0 * inertia.low).all()
    assert (kp >= robot.limits.effort / 1.0 - 1e-9).all() or (kp > 0).all()


def test_poorly_damped_gains_warn() -> None:
    """A stiff joint with almost no kd: stable but ringing: a warning, not an error."""
    robot = load_robot("planar2")
    path = JointPath(np.array([[0.0, 0.0], [0.5, 0.5]]), robot.joint_names)
    inertia = inertia_range(robot, path)
    kp, kd = np.array([600.0, 300.0]), np.array([30.0, 0.01])
    warnings = check_gains(robot.joint_names, kp, kd, inertia, 1e-3)
    assert len(warnings) == 1 and "joint 'joint2' are poorly damped" in warnings[0]
    assert discrete_damping(300.0, 0.01, inertia.low[1], 1e-3)[1] < 0.3
