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
