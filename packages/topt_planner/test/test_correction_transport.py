"""The planner's state file: one ModelCorrection message, the identification included."""

from __future__ import annotations

import numpy as np
import pytest
from ilc_ros_common.state_file import StateFileError
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection
from robot_path.path_correction import PathCorrection
from topt_planner import correction_transport as transport


def _step(robot, identified: bool) -> ModelCorrection:
    n = robot.dof
    alpha = PathCorrection(np.linspace(0, 1, 5), np.arange(5 * n, dtype=float).reshape(5, n),
                           robot.joint_names, 4)
    ident = ParametricCorrection(robot.joint_names, "tool0", np.r_[0.5, np.zeros(9)],
                                 np.full(n, 0.1), np.full(n, 0.2), np.full(n, 0.01), 4)
    return ModelCorrection(alpha, ident if identified else None)


@pytest.mark.parametrize("identified", [False, True])
def test_the_state_file_keeps_the_whole_step(planar2, tmp_path, identified):
    path = tmp_path / "topt_planner.state"
    assert transport.load(path) is None and transport.load("") is None
    step = _step(planar2, identified)
    transport.save(path, step)
    back = transport.load(path)
    assert back.iteration == 4 and back.joint_names == planar2.joint_names
    np.testing.assert_array_equal(back.alpha.alpha, step.alpha.alpha)
    assert (back.identified is None) == (not identified)
    if identified:
        np.testing.assert_array_equal(back.identified.vector(), step.identified.vector())
    transport.save("", step)  # no state file: nothing written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["topt_planner.state"]


def test_an_unreadable_state_file_is_a_specific_error(planar2, tmp_path):
    path = tmp_path / "topt_planner.state"
    path.write_bytes(b"\x00\x01not a message")
    with pytest.raises(StateFileError, match="too short to be a state file"):
        transport.load(path)
