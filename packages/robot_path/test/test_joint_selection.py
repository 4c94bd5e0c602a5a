"""Joint states as drivers publish them (robot_path.joint_selection)."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.joint_selection import JointSelection, JointSelectionError

MODEL = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")


def test_alphabetical_order_with_extra_joints_gives_the_model_order():
    sel = JointSelection(MODEL)
    names = sorted([*MODEL, "finger_joint1", "finger_joint2"])
    values = {n: float(i) for i, n in enumerate(names)}
    got = sel.select(names, [values[n] for n in names])
    assert got.tolist() == [values[n] for n in MODEL]
    batch = np.array([[values[n] + k for n in names] for k in range(3)])
    assert np.array_equal(sel.select(names, batch), np.array([[values[n] + k for n in MODEL]
                                                              for k in range(3)]))


def test_effort_scale_turns_currents_into_newton_metres_and_back():
    sel = JointSelection(MODEL, [10.0, 12.0, 8.0])
    current = np.array([1.0, 2.0, 3.0])
    tau = sel.effort(MODEL, current)
    assert tau.tolist() == [10.0, 24.0, 24.0]
    assert np.allclose(sel.to_published(tau), current)
    assert JointSelection(MODEL).effort(MODEL, current).tolist() == current.tolist()


def test_missing_repeated_and_bad_input_are_named():
    sel = JointSelection(MODEL)
    with pytest.raises(JointSelectionError, match=r"lack the model's joints \['elbow_joint'\]"):
        sel.select(MODEL[:2], [0.0, 0.0])
    with pytest.raises(JointSelectionError, match="repeat"):
        sel.select([*MODEL, MODEL[0]], [0.0] * 4)
    with pytest.raises(JointSelectionError, match="3 values for 4 names"):
        sel.select([*MODEL, "x"], [0.0] * 3)
    with pytest.raises(JointSelectionError, match="1 or 3 values"):
        JointSelection(MODEL, [1.0, 2.0])
    with pytest.raises(JointSelectionError, match="non-zero"):
        JointSelection(MODEL, [1.0, 0.0, 1.0])
