"""Robot loading (shipped models, user files, MJCF text) and the batched dynamics."""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest
from robot_path.robot_model import RobotModelError, load_robot, models_dir


@pytest.mark.parametrize("name, dof, first", [("ur5e", 6, "shoulder_pan_joint"),
                                              ("panda", 7, "panda_joint1"),
                                              ("planar2", 2, "joint1")])
def test_shipped_robots(name, dof, first):
    robot = load_robot(name)
    assert robot.dof == dof and robot.joint_names[0] == first
    assert robot.limits.names == robot.joint_names
    assert np.all(robot.limits.effort > 0) and np.all(robot.limits.velocity > 0)


def test_rnea_batch_equals_single_calls():
    robot = load_robot("panda")
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, (50, 7)) for _ in range(3))
    batch = robot.rnea(q, qd, qdd)
    single = np.array([pin.rnea(robot.model, robot.model.createData(), *x)
                       for x in zip(q, qd, qdd)])
    assert batch.shape == (50, 7) and np.allclose(batch, single, rtol=0, atol=1e-10)
    assert np.allclose(robot.rnea(q[0], qd[0], qdd[0]), single[0], atol=1e-10)
    assert np.allclose(robot.rnea(q[:1], qd[:1], qdd[:1]), single[:1], atol=1e-10)
    with pytest.raises(ValueError, match=r"shape \(K, 7\)"):
        robot.rnea(q[:, :6], qd[:, :6], qdd[:, :6])


def test_inverse_dynamics_adds_friction():
    robot = load_robot("planar2").with_friction(np.array([1.0, 2.0]), np.array([0.5, 0.0]))
    q = np.array([[0.1, 0.2], [0.3, -0.4]])
    qd = np.array([[1.0, -2.0], [-0.5, 0.0]])
    qdd = np.zeros((2, 2))
    friction = np.array([[1.5, -2.0], [-1.25, 0.0]])
    assert np.allclose(robot.inverse_dynamics(q, qd, qdd) - robot.rnea(q, qd, qdd), friction)
    # Gravity of the outstretched planar arm: (4.0 * 0.25 + 2.5 * 0.7) * 9.81 on joint 1.
    g = robot.rnea(np.zeros(2), np.zeros(2), np.zeros(2))
    assert abs(g[0]) == pytest.approx((4.0 * 0.25 + 2.5 * 0.7) * 9.81, rel=1e-6)


def test_xml_text_variant_changes_the_dynamics():
    src = (models_dir() / "planar2" / "planar2.xml").read_text()
    site = '<site name="tool0_site"'
    assert src.count(site) == 1
    payload = ('<body name="payload"><inertial pos="0 0 0" mass="1" '
               'diaginertia="1e-3 1e-3 1e-3"/></body>\n            ')
    heavy = load_robot("planar2", xml_text=src.replace(site, payload + site))
    light = load_robot("planar2")
    zero = np.zeros(2)
    extra = heavy.rnea(zero, zero, zero) - light.rnea(zero, zero, zero)
    assert np.abs(extra) == pytest.approx([1.0 * 9.81 * 0.9, 1.0 * 9.81 * 0.4], rel=1e-6)
    assert heavy.joint_names == light.joint_names


def test_user_files_and_errors(tmp_path):
    src = models_dir() / "planar2"
    shutil.copy(src / "planar2.xml", tmp_path / "arm.xml")
    with pytest.raises(RobotModelError, match="no limits file for"):
        load_robot(str(tmp_path / "arm.xml"))
    shutil.copy(src / "limits.yaml", tmp_path / "limits.yaml")
    assert load_robot(str(tmp_path / "arm.xml")).name == "arm"
    with pytest.raises(RobotModelError, match="neither a shipped robot"):
        load_robot(str(tmp_path / "missing.xml"))
    (tmp_path / "arm.sdf").write_text("<sdf/>")
    with pytest.raises(RobotModelError, match=r"unknown robot description type '.sdf'"):
        load_robot(str(tmp_path / "arm.sdf"), str(tmp_path / "limits.yaml"))
    with pytest.raises(RobotModelError, match="friction vectors must have 2 entries"):
        load_robot("planar2").with_friction(np.zeros(3), np.zeros(3))


def test_robot_model_pickles_after_batched_use():
    import pickle

    robot = load_robot("planar2")
    q = np.random.default_rng(4).uniform(-1, 1, (5, 2))
    tau = robot.rnea(q, q, q)  # creates the batch pool
    clone = pickle.loads(pickle.dumps(robot))
    assert np.array_equal(clone.rnea(q, q, q), tau)
