"""The link tree of ``/tf`` (robot_path.link_frames) and the URDF of ``/robot_description``
(robot_path.robot_description), against pinocchio's forward kinematics of real descriptions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from robot_path.link_frames import LinkFrames, LinkFramesError, chain_poses
from robot_path.robot_description import generated_urdf, urdf_text
from robot_path.robot_model import load_robot

PANDA = ("package://example-robot-data/robots/panda_description/urdf/panda.urdf",
         "package://robot_path/models/example_robot_data/panda_joint_limits.yaml",
         tuple(f"panda_joint{i}" for i in range(1, 8)))


@pytest.fixture(scope="module", params=["panda", "ur5e", "planar2"])
def robot(request):
    if request.param == "panda":
        return load_robot(PANDA[0], PANDA[1], joints=PANDA[2])
    return load_robot(request.param)


def test_chained_transforms_are_the_forward_kinematics(robot):
    frames = LinkFrames(robot)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, robot.dof)
        tree = frames.transforms(q, static=True) + frames.transforms(q, static=False)
        poses = chain_poses(tree, frames.root)
        for link, pose in frames.world_poses(q).items():
            err = np.abs(poses[link].homogeneous - pose.homogeneous).max()
            assert err < 1e-12, f"{robot.name} link {link}: {err:.3g}"


def test_links_behind_no_controlled_joint_are_static():
    robot = load_robot(PANDA[0], PANDA[1], joints=PANDA[2])
    frames = LinkFrames(robot)
    q = np.zeros(robot.dof)
    static = {t.child for t in frames.transforms(q, static=True)}
    moving = {t.child for t in frames.transforms(q, static=False)}
    # the fingers are locked (not controlled), the hand is fixed to the flange
    assert {"panda_leftfinger", "panda_rightfinger", "panda_hand", "panda_link8"} <= static
    assert moving == {f"panda_link{i}" for i in range(1, 8)}
    ghost = frames.transforms(q, static=True, prefix="reference/")
    assert ghost[0].parent == "panda_link0" and ghost[0].child == "reference/panda_link0"


def test_wrong_joint_positions_are_named():
    frames = LinkFrames(load_robot("planar2"))
    with pytest.raises(LinkFramesError, match="2 joint positions"):
        frames.full_q(np.zeros(3))
    with pytest.raises(LinkFramesError, match="not finite"):
        frames.full_q(np.array([0.0, np.nan]))


@pytest.mark.parametrize("name", ["ur5e", "planar2"])
def test_the_generated_urdf_of_an_mjcf_robot_moves_like_it(name, tmp_path):
    robot = load_robot(name)
    frames = LinkFrames(robot)
    text = urdf_text(robot, frames)
    assert text == generated_urdf(robot, frames)
    model = pin.buildModelFromXML(text)
    assert tuple(model.names[1:]) == robot.joint_names
    data = model.createData()
    q = np.random.default_rng(5).uniform(-1, 1, robot.dof)
    pin.framesForwardKinematics(model, data, q)
    for link, pose in frames.world_poses(q).items():
        err = np.abs(data.oMf[model.getFrameId(link)].homogeneous - pose.homogeneous).max()
        assert err < 1e-12, f"{name} link {link}: {err:.3g}"


def test_a_urdf_robot_is_described_by_its_own_file():
    robot = load_robot(PANDA[0], PANDA[1], joints=PANDA[2])
    assert urdf_text(robot) == robot.description.read_text()
