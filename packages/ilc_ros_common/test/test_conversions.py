"""conversions: arrays <-> standard ROS messages (references, times, the learner's state)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from ilc_ros_common.conversions import (
    msg_to_reference,
    reference_to_msg,
    seconds_to_duration,
    seconds_to_time,
    time_to_seconds,
)
from robot_path.reference import JointReference, ReferenceError
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NAMES = ("shoulder", "elbow")


def _reference(**changes) -> JointReference:
    t = np.array([0.0, 0.002, 0.004, 0.25])
    rng = np.random.default_rng(3)
    base = {"joint_names": NAMES, "t": t, "positions": rng.normal(size=(4, 2)),
            "velocities": rng.normal(size=(4, 2)), "accelerations": rng.normal(size=(4, 2)),
            "effort": rng.normal(size=(4, 2))}
    base.update(changes)
    return JointReference(**base)


def _stamp_ns(d) -> int:
    return d.sec * 1_000_000_000 + d.nanosec


# --- references -------------------------------------------------------------------------------

@pytest.mark.parametrize("absent", [(), ("velocities",), ("accelerations",), ("effort",),
                                    ("velocities", "accelerations", "effort")])
def test_reference_round_trip(absent):
    ref = _reference(**{name: None for name in absent})
    msg = reference_to_msg(ref, frame_id="world")
    assert msg.header.frame_id == "world"
    assert _stamp_ns(msg.header.stamp) == 0  # start on receipt
    assert list(msg.joint_names) == list(NAMES)
    assert len(msg.points) == ref.t.size
    for name in ("velocities", "accelerations", "effort"):
        sizes = {len(getattr(p, name)) for p in msg.points}
        assert sizes == ({0} if name in absent else {2}), name
    assert [_stamp_ns(p.time_from_start) for p in msg.points] == [0, 2_000_000, 4_000_000,
                                                                   250_000_000]

    back = msg_to_reference(msg)
    assert back.joint_names == NAMES
    np.testing.assert_allclose(back.t, ref.t, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(back.positions, ref.positions)
    for name in ("velocities", "accelerations", "effort"):
        if name in absent:
            assert getattr(back, name) is None, name
        else:
            np.testing.assert_array_equal(getattr(back, name), getattr(ref, name))


def _trajectory(names=NAMES, points=None) -> JointTrajectory:
    if points is None:
        points = [{"positions": [0.0, 0.1]}, {"positions": [0.2, 0.3]}]
    msg = JointTrajectory(joint_names=list(names))
    for k, fields in enumerate(points):
        p = JointTrajectoryPoint(**fields)
        p.time_from_start = Duration(sec=k, nanosec=0)
        msg.points.append(p)
    return msg


@pytest.mark.parametrize("msg, message", [
    (_trajectory(points=[]), "trajectory has no points"),
    (_trajectory(names=()), "trajectory has no joint names"),
    (_trajectory(points=[{"velocities": [0.0, 0.0]}, {"velocities": [0.0, 0.0]}]),
     "trajectory points have no positions"),
    (_trajectory(points=[{"positions": [0.0, 0.1]}, {"positions": [0.2]}]),
     r"point 1 has 1 positions, expected 2 \(one per joint\)"),
    (_trajectory(points=[{"positions": [0.0, 0.1, 0.2]}, {"positions": [0.2, 0.3, 0.4]}]),
     r"point 0 has 3 positions, expected 2"),
    (_trajectory(points=[{"positions": [0.0, 0.1], "velocities": [1.0, 1.0]},
                         {"positions": [0.2, 0.3]}]),
     r"point 1 has 0 velocities, expected 2"),
    (_trajectory(points=[{"positions": [0.0, 0.1]},
                         {"positions": [0.2, 0.3], "accelerations": [1.0, 1.0]}]),
     r"point 0 has 0 accelerations, expected 2"),
    (_trajectory(points=[{"positions": [0.0, 0.1], "effort": [1.0]},
                         {"positions": [0.2, 0.3], "effort": [1.0]}]),
     r"point 0 has 1 effort, expected 2"),
])
def test_msg_to_reference_rejects_inconsistent_messages(msg, message):
    with pytest.raises(ReferenceError, match=message):
        msg_to_reference(msg)


def test_msg_to_reference_reads_time_from_start():
    msg = _trajectory()
    msg.points[1].time_from_start = Duration(sec=1, nanosec=500_000_000)
    ref = msg_to_reference(msg)
    np.testing.assert_allclose(ref.t, [0.0, 1.5], rtol=0, atol=1e-12)
    assert ref.duration == pytest.approx(1.5, abs=1e-12)
    assert ref.velocities is None and ref.accelerations is None and ref.effort is None


# --- times ------------------------------------------------------------------------------------

@pytest.mark.parametrize("seconds, sec, nanosec", [
    (0.0, 0, 0),
    (1.5, 1, 500_000_000),
    (0.002, 0, 2_000_000),
    (1.9999999999, 2, 0),            # rounds up across the second: carry into sec
    (2.9999999994, 2, 999_999_999),  # rounds down: no carry
    (2.5e-10, 0, 0),                 # below half a nanosecond
    (7.5e-10, 0, 1),                 # above half a nanosecond
    (1_000_000.123456789, 1_000_000, 123_456_789),
])
def test_seconds_to_duration_and_time_round_to_the_nanosecond(seconds, sec, nanosec):
    for conv in (seconds_to_duration, seconds_to_time):
        msg = conv(seconds)
        assert (msg.sec, msg.nanosec) == (sec, nanosec), conv.__name__
        assert 0 <= msg.nanosec < 1_000_000_000


def test_seconds_to_duration_negative_keeps_nanosec_in_range():
    d = seconds_to_duration(-0.25)
    assert (d.sec, d.nanosec) == (-1, 750_000_000)
    assert d.sec + d.nanosec * 1e-9 == pytest.approx(-0.25, abs=1e-12)


@pytest.mark.parametrize("seconds", [1_700_000_000.25, 2_000_000_000.5, 4_000_000_000.75])
def test_seconds_to_time_epoch_scale_stamps(seconds):
    # Wall-clock scale stamps (Time.sec is unsigned 32 bit, so past 2^31 s still fits): the
    # whole seconds are exact and the fraction is right to well under a microsecond (the double
    # itself resolves ~0.5 us there).
    t = seconds_to_time(seconds)
    assert isinstance(t, Time)
    assert t.sec == math.floor(seconds)
    assert 0 <= t.nanosec < 1_000_000_000
    assert abs(t.nanosec - (seconds - math.floor(seconds)) * 1e9) < 1_000
    if seconds < 2**31:
        d = seconds_to_duration(seconds)
        assert (d.sec, d.nanosec) == (t.sec, t.nanosec)


@pytest.mark.parametrize("seconds", [0.0, 0.001, 1.25, 12.3456789, 86_400.000000001])
def test_seconds_round_trip(seconds):
    d = seconds_to_duration(seconds)
    assert d.sec + d.nanosec * 1e-9 == pytest.approx(seconds, abs=1e-9)
    assert time_to_seconds(seconds_to_time(seconds)) == pytest.approx(seconds, abs=1e-9)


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
