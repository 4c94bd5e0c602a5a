"""Vendor URDFs as plants (robot_sim.true_plant): the example-robot-data UR5 and Panda built
into MuJoCo from the nominal model, the nominal/plant consistency check and the oracle model."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from robot_path.robot_model import load_robot
from robot_sim.true_plant import (
    PlantConsistencyError,
    PlantMismatch,
    check_plant_consistency,
    make_plant_xml,
    true_plant_model,
)

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
ARM7 = tuple(f"panda_joint{i}" for i in range(1, 8))
UR5_LIMITS = "package://robot_path/models/example_robot_data/ur5_joint_limits.yaml"


def test_panda_plant_has_the_arm_joints_and_agrees_with_the_model() -> None:
    arm = load_robot(PANDA, joints=ARM7, locked_positions=[0.04])
    q7 = np.array([0.3, -0.5, 0.2, -1.8, 0.4, 1.5, 0.6])
    g_arm = pin.computeGeneralizedGravity(arm.model, arm.data, q7)
    m = mujoco.MjModel.from_xml_string(make_plant_xml(arm, PlantMismatch()))
    assert tuple(m.joint(j).name for j in range(m.njnt)) == ARM7
    assert check_plant_consistency(arm) < 1e-5
    d = mujoco.MjData(m)
    d.qpos[:] = q7
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qfrc_bias, g_arm, atol=1e-4)


def test_urdf_plant_and_oracle(tmp_path) -> None:
    robot = load_robot(UR5, UR5_LIMITS)
    assert check_plant_consistency(robot) < 1e-5
    mismatch = PlantMismatch(payload_mass=5.0, payload_com=np.array([0.0, 0.0, 0.06]),
                             damping=np.full(6, 2.0), frictionloss=np.full(6, 1.0),
                             armature=np.full(6, 0.1))
    oracle = true_plant_model(robot, UR5_LIMITS, mismatch)
    np.testing.assert_allclose(oracle.viscous, 2.0)
    np.testing.assert_allclose(oracle.coulomb, 1.0)
    q = np.array([0.1, -1.2, 1.0, -0.5, 0.3, 0.2])
    dg = oracle.rnea(q, np.zeros(6), np.zeros(6)) - robot.rnea(q, np.zeros(6), np.zeros(6))
    assert abs(dg[1]) > 10.0  # the 5 kg payload on tool0 loads the shoulder


def test_plant_keeps_the_mjcf_attributes_and_adds_the_mismatch(tmp_path) -> None:
    from robot_path.robot_model import models_dir

    src = (models_dir() / "planar2" / "planar2.xml").read_text()
    assert 'name="joint1"' in src
    own = src.replace('name="joint1"', 'name="joint1" damping="0.7" frictionloss="0.3" '
                                       'armature="0.05"', 1)
    f = tmp_path / "planar2.xml"
    f.write_text(own)
    (tmp_path / "limits.yaml").write_text((models_dir() / "planar2" / "limits.yaml").read_text())
    robot = load_robot(str(f))
    # the nominal model knows the description's own friction and armature
    assert (robot.viscous[0], robot.coulomb[0]) == (0.7, 0.3)
    m = mujoco.MjModel.from_xml_string(make_plant_xml(robot, PlantMismatch(
        damping=np.array([0.4, 0.2]), frictionloss=np.array([0.5, 0.3]),
        armature=np.array([0.02, 0.01]))))
    np.testing.assert_allclose(m.dof_damping, [1.1, 0.2])
    np.testing.assert_allclose(m.dof_frictionloss, [0.8, 0.3])
    np.testing.assert_allclose(m.dof_armature, [0.07, 0.01])


def test_consistency_check_names_the_body() -> None:
    robot = load_robot("planar2")
    robot.model.inertias[2] = pin.Inertia(robot.model.inertias[2].mass * 1.5,
                                          robot.model.inertias[2].lever,
                                          robot.model.inertias[2].inertia)
    with pytest.raises(PlantConsistencyError, match=r"body 'link2' \(joint 'joint2'\): the "
                                                    r"plant carries 2.5 kg, the nominal model "
                                                    r"3.75 kg"):
        check_plant_consistency(robot)


def test_xacro_leftovers_and_relative_meshes(tmp_path) -> None:
    """Unexpanded xacro names and relative (missing) mesh paths: model and plant still build."""
    from robot_path.description import resolve_package_uri

    src = resolve_package_uri(UR5).read_text()
    text = (src.replace('"wrist_3_link"', '"${prefix}wrist_3_link"')
            .replace('"elbow_joint"', '"$(arg prefix)elbow_joint"')
            .replace("package://example-robot-data/robots/ur_description/meshes", "meshes"))
    f = tmp_path / "ur5_xacro_leftovers.urdf"
    f.write_text(text)
    robot = load_robot(str(f))
    assert robot.joint_names[2] == "$(arg prefix)elbow_joint"
    assert check_plant_consistency(robot) < 1e-5
    m = mujoco.MjModel.from_xml_string(make_plant_xml(robot, PlantMismatch(payload_mass=1.0)))
    names = [m.body(i).name for i in range(m.nbody)]
    assert "${prefix}wrist_3_link" in names and "payload" in names
