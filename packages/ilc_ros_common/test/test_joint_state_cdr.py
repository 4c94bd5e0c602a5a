"""joint_state_cdr: the bytes rclpy serializes for joint_state_msg / Clock, read back to the same
stamps and arrays, and None (rclpy's turn) for messages that do not fit the template."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from ilc_ros_common.conversions import joint_state_msg, seconds_to_time, time_to_seconds
from ilc_ros_common.speedups.joint_state_cdr import JointStateCdr, clock_cdr
from rclpy.serialization import deserialize_message, serialize_message
from robot_path.stamps import to_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

UR5E = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
        "wrist_2_joint", "wrist_3_joint")
CASES = [UR5E, ("a", "bb"), ("only",), ("abc", "de", "f", "ghij", "k", "lm", "nopqr")]
STAMPS = np.array([0.0, 0.002, 1.0 - 5e-10, 12.3456789012, 1e6 + 0.5, 2.0000000005, 7.25])


def samples(n: int, k: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return tuple(rng.normal(size=(k, n)) * 10.0 ** rng.integers(-8, 8, size=(k, n))
                 for _ in range(3))


def assert_same_bytes(ours: bytes, theirs: bytes) -> None:
    """Equal outside the alignment padding (zero here, uninitialized in rclpy) up to the end
    of the message (rclpy's buffer may hold unused bytes after it)."""
    assert len(ours) <= len(theirs)
    differ = [i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b]
    assert all(ours[i] == 0 for i in differ), f"non-padding bytes differ at {differ[:10]}"


@pytest.mark.parametrize("names", CASES)
def test_encode_equals_rclpy_serialization(names):
    q, qd, tau = samples(len(names), STAMPS.size)
    rows = JointStateCdr(names).encode(to_ns(STAMPS), q, qd, tau)
    assert rows.shape[0] == STAMPS.size
    for k, t in enumerate(STAMPS):
        msg = joint_state_msg(names, float(t), q[k], qd[k], tau[k])
        theirs = serialize_message(msg)
        ours = bytes(rows[k])
        assert_same_bytes(ours, theirs)
        assert deserialize_message(ours, JointState) == msg


def test_frame_id():
    q, qd, tau = samples(3, 1, seed=2)
    cdr = JointStateCdr(("j1", "j2", "j3"), frame_id="base_link")
    ours = bytes(cdr.encode(np.array([4_500_000_000]), q, qd, tau)[0])
    msg = joint_state_msg(("j1", "j2", "j3"), 4.5, q[0], qd[0], tau[0])
    msg.header.frame_id = "base_link"
    assert_same_bytes(ours, serialize_message(msg))
    assert deserialize_message(ours, JointState) == msg


@pytest.mark.parametrize("names", CASES)
def test_decode_equals_rclpy_deserialization(names):
    """rclpy's own bytes (not ours) read back to what deserialize_message gives."""
    cdr = JointStateCdr(names)
    q, qd, tau = samples(len(names), STAMPS.size, seed=1)
    for k, t in enumerate(STAMPS):
        data = serialize_message(joint_state_msg(names, float(t), q[k], qd[k], tau[k]))
        msg = deserialize_message(data, JointState)
        stamp, pos, vel, eff = cdr.decode(data)
        assert stamp == time_to_seconds(msg.header.stamp)
        np.testing.assert_array_equal(pos, np.asarray(msg.position))
        np.testing.assert_array_equal(vel, np.asarray(msg.velocity))
        np.testing.assert_array_equal(eff, np.asarray(msg.effort))


def _msg(**changes) -> JointState:
    msg = joint_state_msg(UR5E, 1.5, np.ones(6), np.zeros(6), np.full(6, 2.0))
    for k, v in changes.items():
        setattr(msg, k, v)
    return msg


@pytest.mark.parametrize("changes", [
    {"name": list(UR5E[::-1])},
    {"name": list(UR5E[:5])},
    {"name": [*UR5E[:5], "wrist_3_joinT"]},
    {"position": [1.0] * 5},
    {"velocity": []},
    {"effort": [1.0] * 7},
])
def test_decode_leaves_other_messages_to_rclpy(changes):
    assert JointStateCdr(UR5E).decode(serialize_message(_msg(**changes))) is None


def test_decode_other_frame_and_short_bytes():
    msg = _msg()
    msg.header.frame_id = "x"
    cdr = JointStateCdr(UR5E)
    assert cdr.decode(serialize_message(msg)) is None
    good = serialize_message(_msg())
    assert cdr.decode(good) is not None
    assert cdr.decode(good[:cdr.size]) is None
    assert cdr.decode(b"\x00\x00" + good[2:]) is None  # big-endian encapsulation id


@pytest.mark.parametrize("t", [0.0, 0.01, 3.1415926535, 123456.000000001, 1.0 - 4e-10])
def test_clock_bytes(t):
    msg = Clock(clock=seconds_to_time(t))
    assert_same_bytes(clock_cdr(t), serialize_message(msg))
    assert deserialize_message(clock_cdr(t), Clock).clock == msg.clock
    assert isinstance(msg.clock, Time)
