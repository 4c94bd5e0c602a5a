"""Vendor URDFs in robot_path: the example-robot-data UR5 and Panda as they are, joint selection
with locking, limits from the URDF and a MoveIt joint_limits.yaml."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from robot_path.description import DescriptionError, resolve_package_uri
from robot_path.limits import LimitsError
from robot_path.robot_model import RobotModelError, load_robot

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
ARM7 = tuple(f"panda_joint{i}" for i in range(1, 8))
UR5_LIMITS = "package://robot_path/models/example_robot_data/ur5_joint_limits.yaml"


def test_the_vendor_files_are_what_a_new_user_has() -> None:
    text = resolve_package_uri(UR5).read_text()
    assert "package://example-robot-data/robots/ur_description/meshes" in text
    assert ".dae" in text
    with pytest.raises(DescriptionError, match="package 'no_such_pkg' has no file"):
        resolve_package_uri("package://no_such_pkg/robot.urdf")


def test_ur5_limits_come_from_the_urdf_and_the_moveit_file() -> None:
    bare = load_robot(UR5)
    np.testing.assert_array_equal(bare.limits.effort, [150, 150, 150, 28, 28, 28])
    np.testing.assert_array_equal(bare.limits.velocity, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert bare.limits.lower[2] == pytest.approx(-np.pi) and bare.limits.upper[0] > 6.28
    assert np.isinf(bare.limits.acceleration).all()  # a URDF holds no acceleration limit
    robot = load_robot(UR5, UR5_LIMITS)
    np.testing.assert_array_equal(robot.limits.acceleration, 40.0)
    np.testing.assert_array_equal(robot.limits.effort, bare.limits.effort)


def test_moveit_and_project_overrides(tmp_path) -> None:
    moveit = tmp_path / "joint_limits.yaml"
    moveit.write_text("joint_limits:\n"
                      "  elbow_joint: {has_velocity_limits: true, max_velocity: 1.5,\n"
                      "                has_effort_limits: true, max_effort: 90.0,\n"
                      "                has_acceleration_limits: true, max_acceleration: 7.0,\n"
                      "                has_position_limits: true, min_position: -2.0,\n"
                      "                max_position: 2.0}\n"
                      "  wrist_1_joint: {has_velocity_limits: false, max_velocity: 99.0}\n")
    r = load_robot(UR5, str(moveit))
    assert (r.limits.velocity[2], r.limits.effort[2], r.limits.acceleration[2]) == (1.5, 90, 7)
    assert (r.limits.lower[2], r.limits.upper[2]) == (-2.0, 2.0)
    assert r.limits.velocity[3] == 3.2  # has_velocity_limits: false keeps the URDF's
    project = tmp_path / "limits.yaml"
    project.write_text("joints:\n  shoulder_pan_joint: {effort: 100.0, velocity: 2.0, "
                       "acceleration: 5.0, coulomb: 1.5}\n")
    r = load_robot(UR5, str(project))
    assert (r.limits.effort[0], r.limits.acceleration[0], r.coulomb[0]) == (100.0, 5.0, 1.5)
    assert r.limits.effort[1] == 150.0  # the others keep the URDF's


def test_a_missing_limit_names_the_joint_and_the_files(tmp_path) -> None:
    urdf = resolve_package_uri(UR5).read_text().replace(
        '<limit effort="150.0" lower="-3.14159265359" upper="3.14159265359" velocity="3.15"/>',
        '<limit lower="-3.14159265359" upper="3.14159265359" velocity="3.15"/>')
    f = tmp_path / "ur5_no_effort.urdf"
    f.write_text(urdf)
    with pytest.raises(LimitsError, match=rf"joint 'elbow_joint' has no effort limit in "
                                              rf"{f}"):
        load_robot(str(f))
    bad = tmp_path / "typo.yaml"
    bad.write_text("joint_limits:\n  elbo_joint: {has_velocity_limits: true, max_velocity: 1}\n")
    with pytest.raises(LimitsError, match=r"typo.yaml: names joints \['elbo_joint'\]"):
        load_robot(UR5, str(bad))
    with pytest.raises(RobotModelError, match=r"limits file .*missing\.yaml does not exist"):
        load_robot(UR5, str(tmp_path / "missing.yaml"))


def test_panda_fingers_locked_in_the_model() -> None:
    full = load_robot(PANDA)
    assert full.dof == 9 and full.joint_names[-2:] == ("panda_finger_joint1",
                                                       "panda_finger_joint2")
    arm = load_robot(PANDA, joints=ARM7, locked_positions=[0.04])
    assert arm.joint_names == ARM7
    assert arm.locked == {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
    # locking keeps the fingers' mass on the hand: same gravity torque as the full model with
    # the fingers held at 0.04 m
    q7 = np.array([0.3, -0.5, 0.2, -1.8, 0.4, 1.5, 0.6])
    q9 = np.concatenate([q7, [0.04, 0.04]])
    g_full = pin.computeGeneralizedGravity(full.model, full.data, q9)[:7]
    g_arm = pin.computeGeneralizedGravity(arm.model, arm.data, q7)
    np.testing.assert_allclose(g_arm, g_full, atol=1e-10)
    with pytest.raises(RobotModelError, match=r"robot.joints names \['panda_joint8'\]"):
        load_robot(PANDA, joints=("panda_joint1", "panda_joint8"))
    with pytest.raises(RobotModelError, match=r"robot\.locked_positions has 3 values but 2"):
        load_robot(PANDA, joints=ARM7, locked_positions=[0.0, 0.0, 0.0])
    with pytest.raises(RobotModelError, match=r"locked position 0\.5 of joint "
                                              "'panda_finger_joint1' is outside its range"):
        load_robot(PANDA, joints=ARM7, locked_positions=[0.5])
