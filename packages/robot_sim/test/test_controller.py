"""The controller's law of one step (robot_sim.controller.control_law) on Python floats."""

from __future__ import annotations

import math

import numpy as np
import pytest
from robot_sim.controller import ControllerError, ControllerGains, control_law


def test_the_law_is_pd_plus_feedforward_then_saturation_per_joint():
    gains = ControllerGains(np.array([100.0, 50.0, 10.0, 20.0]), np.array([10.0, 5.0, 1.0, 2.0]))
    limit = np.array([20.0, 30.0, 5.0, 8.0])
    law = control_law(gains, limit)
    tau_ff, q_r, qd_r = [1.0, -2.0, 0.5, 4.0], [0.1, 0.2, 0.3, 0.5], [1.0, 0.0, -1.0, 0.0]
    q_m, qd_m = [0.0, 0.9, 0.3, 0.0], [0.5, 0.0, math.nan, 0.0]
    cmd, tau = law(tau_ff, q_r, qd_r, iter(q_m), iter(qd_m))  # iterables: the plant passes maps
    # joint 0: 1 + 100 * 0.1 + 10 * 0.5 = 16 (inside); joint 1: -2 + 50 * -0.7 = -37 (clipped)
    assert cmd[:2] == [1.0 + 100.0 * (0.1 - 0.0) + 10.0 * (1.0 - 0.5),
                       -2.0 + 50.0 * (0.2 - 0.9) + 5.0 * (0.0 - 0.0)]
    assert tau[:2] == [cmd[0], -30.0]
    assert cmd[3] == 4.0 + 20.0 * 0.5 and tau[3] == 8.0  # joint 3: 14 N m, clipped to +8
    assert math.isnan(cmd[2]) and math.isnan(tau[2])  # a NaN measurement is not clipped away
    # the vector form of the same law, row by row: the same bits
    expected = (np.array(tau_ff) + gains.kp * (np.array(q_r) - q_m)
                + gains.kd * (np.array(qd_r) - qd_m))
    np.testing.assert_array_equal(cmd, expected)
    np.testing.assert_array_equal(tau, np.minimum(np.maximum(expected, -limit), limit))


def test_the_law_needs_one_limit_per_gain():
    with pytest.raises(ControllerError, match="3 gains but 2 torque limits"):
        control_law(ControllerGains.uniform(3, 1.0, 0.1), np.array([1.0, 2.0]))
