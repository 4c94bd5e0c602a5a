"""diagnostics: one status per report, levels and figures as key/values read back."""

from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from ilc_ros_common.diagnostics import diagnostic_msg, diagnostic_values


@pytest.mark.parametrize("level, expected", [
    ("ok", DiagnosticStatus.OK), ("warn", DiagnosticStatus.WARN),
    ("error", DiagnosticStatus.ERROR), ("stale", DiagnosticStatus.STALE)])
def test_diagnostic_msg_levels(level, expected):
    arr = diagnostic_msg(12.5, "robot_sim: run", "planar2", level, "done", {})
    assert len(arr.status) == 1
    st = arr.status[0]
    assert st.level == expected
    assert (st.name, st.hardware_id, st.message) == ("robot_sim: run", "planar2", "done")
    assert (arr.header.stamp.sec, arr.header.stamp.nanosec) == (12, 500_000_000)
    assert diagnostic_values(st) == {}


def test_diagnostic_msg_levels_are_distinct_and_ordered():
    levels = [diagnostic_msg(0.0, "n", "h", lv, "", {}).status[0].level
              for lv in ("ok", "warn", "error", "stale")]
    assert [int.from_bytes(b, "little") for b in levels] == [0, 1, 2, 3]


def test_diagnostic_msg_unknown_level_is_rejected():
    with pytest.raises(KeyError):
        diagnostic_msg(0.0, "n", "h", "fatal", "", {})


def test_diagnostic_values_format_floats_exactly_and_non_finite_plainly():
    third = 1.0 / 3.0
    values = {"iteration": 3, "third": third, "tiny": 1.25e-17, "big": 6.02e23,
              "inf": math.inf, "ninf": -math.inf, "nan": math.nan, "status": "optimal",
              "flag": True}
    kv = diagnostic_values(diagnostic_msg(0.0, "n", "h", "ok", "", values).status[0])
    assert list(kv) == list(values)  # order kept
    assert kv["iteration"] == "3"
    assert kv["third"] == "0.3333333333333333"
    assert float(kv["third"]) == third  # repr: no digits lost
    assert float(kv["tiny"]) == 1.25e-17 and float(kv["big"]) == 6.02e23
    assert (kv["inf"], kv["ninf"], kv["nan"]) == ("inf", "-inf", "nan")
    assert float(kv["inf"]) == math.inf and math.isnan(float(kv["nan"]))
    assert kv["status"] == "optimal"
    assert kv["flag"] == "True"


def test_diagnostic_values_format_numpy_floats_as_plain_numbers():
    # np.float64 is a float; its figure must stay parseable by float() on the receiving side.
    values = {"x": np.float64(0.1), "y": np.float64(np.inf), "n": np.int64(4)}
    kv = diagnostic_values(diagnostic_msg(0.0, "n", "h", "ok", "", values).status[0])
    assert float(kv["x"]) == 0.1
    assert kv["y"] == "inf"
    assert kv["n"] == "4"


def test_identified_parameters_round_trip_and_describe_themselves():
    from ilc_ros_common.conversions import msg_to_parametric, parametric_to_msg
    from robot_path.parametric import ParametricCorrection, ParametricError

    joints = ("shoulder", "elbow")
    p = ParametricCorrection(joints, "tool0", np.arange(10.0), np.array([0.5, 0.3]),
                             np.array([0.4, 0.2]), np.array([0.02, 0.01]), 3)
    msg = parametric_to_msg(p)
    assert msg.layout.data_offset == 3 and msg.layout.dim[0].size == 16
    labels = msg.layout.dim[0].label.split(",")
    assert labels[:2] == ["tool0:m", "tool0:mcx"] and labels[10:12] == ["coulomb:shoulder",
                                                                         "coulomb:elbow"]
    back = msg_to_parametric(msg)
    assert back.joint_names == joints and back.payload_body == "tool0" and back.iteration == 3
    np.testing.assert_array_equal(back.vector(), p.vector())
    msg.data = msg.data[:-1]
    with pytest.raises(ParametricError, match="hold 15 values, layout says 16"):
        msg_to_parametric(msg)
    msg = parametric_to_msg(p)
    msg.layout.dim[0].label = msg.layout.dim[0].label.replace("viscous:elbow", "damping:elbow")
    with pytest.raises(ParametricError, match="joint labels must be"):
        msg_to_parametric(msg)


def test_normal_equations_round_trip_through_a_state_file(tmp_path):
    from ilc_ros_common.conversions import msg_to_normal_equations, normal_equations_to_msg
    from ilc_ros_common.state_file import load_state, save_state
    from robot_path.parametric import NormalEquations, ParametricError
    from std_msgs.msg import Float64MultiArray

    joints = ("shoulder", "elbow")
    width = 2 + 16 + 16 * 16
    blocks = np.random.default_rng(0).normal(size=(3, width))
    blocks[:, 0] = (1, 2, 3)  # base through run 1, then runs 2 and 3
    state = NormalEquations(joints, "tool0", blocks)
    msg = normal_equations_to_msg(state)
    assert msg.layout.data_offset == 3 and msg.layout.dim[1].label == "tool0;shoulder,elbow"
    save_state(tmp_path / "learner.state.identification", msg)
    back = msg_to_normal_equations(load_state(tmp_path / "learner.state.identification",
                                              Float64MultiArray))
    assert back.joint_names == joints and back.payload_body == "tool0"
    np.testing.assert_array_equal(back.blocks, blocks)  # exact: a restart goes on bit for bit
    msg.data = msg.data[:-1]
    with pytest.raises(ParametricError, match=f"hold {3 * width - 1} values"):
        msg_to_normal_equations(msg)
    with pytest.raises(ParametricError, match="must rise"):
        NormalEquations(joints, "tool0", blocks[[0, 2, 1]])
    with pytest.raises(ParametricError, match="need rows of 274 values"):
        NormalEquations(joints, "tool0", blocks[:, :-1])
