"""Limits YAML parsing and validation."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.limits import JointLimits, LimitsError, limits_from_dict, load_limits

NAMES = ("j1", "j2")


def _data(**j2):
    joint2 = {"effort": 20.0, "velocity": 4.0, **j2}
    return {"joints": {"j1": {"effort": 40.0, "velocity": 3.0, "acceleration": 20.0,
                              "lower": -1.0, "upper": 2.0, "coulomb": 0.5, "viscous": 0.1},
                       "j2": joint2}}


def test_parse_in_description_order_with_defaults(tmp_path):
    f = tmp_path / "limits.yaml"
    f.write_text("joints:\n  j2: {effort: 20, velocity: 4}\n"
                 "  j1: {effort: 40, velocity: 3, acceleration: 20, lower: -1, upper: 2,"
                 " coulomb: 0.5, viscous: 0.1}\n")
    lim = load_limits(f, NAMES)
    assert lim.names == NAMES
    assert np.array_equal(lim.effort, [40.0, 20.0]) and np.array_equal(lim.velocity, [3.0, 4.0])
    assert lim.acceleration[0] == 20.0 and np.isinf(lim.acceleration[1])
    assert lim.lower[1] == -np.inf and lim.upper[1] == np.inf
    assert np.array_equal(lim.coulomb, [0.5, 0.0]) and np.array_equal(lim.viscous, [0.1, 0.0])
    assert np.array_equal(lim.scaled(0.5).effort, [20.0, 10.0])
    assert np.array_equal(lim.scaled(0.5).velocity, lim.velocity)


@pytest.mark.parametrize("j2, message", [
    ({"effort": -5.0}, r"effort limit of joint 'j2' must be > 0, got -5"),
    ({"velocity": 0.0}, r"velocity limit of joint 'j2' must be > 0, got 0"),
    ({"acceleration": -1.0}, r"acceleration limit of joint 'j2' must be > 0"),
    ({"effort": float("nan")}, r"limit 'effort' contains NaN"),
    ({"lower": 1.0, "upper": 0.5}, r"position limits of joint 'j2' need lower < upper"),
    ({"viscous": -0.1}, r"friction coefficients must be >= 0"),
])
def test_invalid_values_name_the_joint(j2, message):
    with pytest.raises(LimitsError, match=message):
        limits_from_dict(_data(**j2), NAMES)


def test_missing_and_extra_joints(tmp_path):
    with pytest.raises(LimitsError, match=r"lacks joints \['j3'\]"):
        limits_from_dict(_data(), ("j1", "j2", "j3"))
    with pytest.raises(LimitsError, match=r"names joints \['j2'\] that the description"):
        limits_from_dict(_data(), ("j1",))
    with pytest.raises(LimitsError, match=r"joint 'j2' has no 'velocity' limit"):
        limits_from_dict({"joints": {"j1": {"effort": 1, "velocity": 1}, "j2": {"effort": 1}}},
                         NAMES)
    with pytest.raises(LimitsError, match="needs a 'joints' mapping"):
        limits_from_dict({"robot": "x"}, NAMES)
    f = tmp_path / "bad.yaml"
    f.write_text("joints:\n  j1: {effort: 1, velocity: 1}\n")
    with pytest.raises(LimitsError, match=r"bad.yaml: limits file lacks joints \['j2'\]"):
        load_limits(f, NAMES)


def test_array_shapes_are_checked():
    with pytest.raises(LimitsError, match=r"limit 'velocity' has shape \(3,\), expected \(2,\)"):
        JointLimits(names=NAMES, effort=np.ones(2), velocity=np.ones(3),
                    acceleration=np.ones(2), lower=-np.ones(2), upper=np.ones(2),
                    coulomb=np.zeros(2), viscous=np.zeros(2))
