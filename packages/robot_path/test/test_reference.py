"""validate_reference: each JointTrajectoryController contract rule is caught by name."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.limits import limits_from_dict
from robot_path.reference import JointReference, ReferenceError, validate_reference

NAMES = ("j1", "j2")
LIMITS = limits_from_dict({"joints": {j: {"effort": 1, "velocity": 1, "lower": -1, "upper": 1}
                                      for j in NAMES}}, NAMES)


def _ref(**changes):
    t = np.array([0.0, 0.1, 0.2])
    base = {"joint_names": NAMES, "t": t, "positions": np.array([[0, 0], [0.1, 0.2], [0.2, 0.3]]),
            "velocities": np.array([[0, 0], [1.0, 0.5], [0, 0]]),
            "accelerations": np.zeros((3, 2)), "effort": np.ones((3, 2))}
    base.update(changes)
    return JointReference(**base)


def test_valid_reference_passes():
    assert validate_reference(_ref(), NAMES, LIMITS) is None
    assert _ref().duration == pytest.approx(0.2)


@pytest.mark.parametrize("changes, message", [
    ({"joint_names": ("j2", "j1")}, r"joint order \['j2', 'j1'\] differs"),
    ({"joint_names": ("j1", "x")}, r"joint names \['j1', 'x'\] do not match"),
    ({"t": np.zeros(0), "positions": np.zeros((0, 2)), "velocities": None,
      "accelerations": None, "effort": None}, "trajectory has no points"),
    ({"positions": None}, "trajectory points have no positions"),
    ({"effort": np.ones((3, 3))}, r"effort has shape \(3, 3\), expected \(3, 2\)"),
    ({"accelerations": np.array([[0, 0], [0, np.nan], [0, 0]])},
     r"accelerations of point 1 joint 'j2' is not finite"),
    ({"t": np.array([0.0, np.inf, 0.2])}, "time_from_start is not finite"),
    ({"t": np.array([-0.1, 0.1, 0.2])}, r"time_from_start of point 0 is negative"),
    ({"t": np.array([0.0, 0.2, 0.2])}, r"not strictly increasing at point 2"),
    ({"velocities": np.array([[0, 0], [1.0, 0.5], [0, 0.01]])},
     r"last point is not at rest: joint 'j2' velocity 0.01"),
    ({"positions": np.array([[0, 0], [1.5, 0.2], [0.2, 0.3]])},
     r"position of point 1 joint 'j1' = 1.5000 rad is outside the limits"),
])
def test_each_rule_is_caught(changes, message):
    with pytest.raises(ReferenceError, match=message):
        validate_reference(_ref(**changes), NAMES, LIMITS)


def test_limits_are_optional():
    validate_reference(_ref(positions=np.array([[0, 0], [1.5, 0.2], [0.2, 0.3]])), NAMES)
