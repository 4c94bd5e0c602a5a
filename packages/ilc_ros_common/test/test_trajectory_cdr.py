"""trajectory_cdr: the same bytes as rclpy's serialization of reference_to_msg, read back to the
same arrays and stamp as msg_to_reference, and the same errors for irregular messages."""

from __future__ import annotations

import numpy as np
import pytest
from ilc_ros_common.conversions import (
    msg_to_reference,
    reference_to_msg,
    seconds_to_time,
    time_to_seconds,
)
from ilc_ros_common.speedups.trajectory_cdr import _read_regular, cdr_to_reference, reference_to_cdr
from rclpy.serialization import deserialize_message, serialize_message
from robot_path.reference import JointReference, ReferenceError
from trajectory_msgs.msg import JointTrajectory

FIELDS = ("t", "positions", "velocities", "accelerations", "effort")


def reference(names: tuple[str, ...], k: int, fields=("qd", "qdd", "tau"), seed: int = 0
              ) -> JointReference:
    rng = np.random.default_rng(seed)
    n = len(names)
    t = np.cumsum(rng.uniform(1e-4, 2e-3, k)) - 1e-4
    arrays = {f: (rng.normal(size=(k, n)) if f in fields else None) for f in ("qd", "qdd", "tau")}
    return JointReference(names, t, rng.normal(size=(k, n)), arrays["qd"], arrays["qdd"],
                          effort=arrays["tau"])


def rclpy_bytes(ref: JointReference, stamp_s: float, frame_id: str = "") -> bytes:
    msg = reference_to_msg(ref, frame_id)
    msg.header.stamp = seconds_to_time(stamp_s)
    return serialize_message(msg)


CASES = [
    (("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
      "wrist_2_joint", "wrist_3_joint"), 3000, ("qd", "qdd", "tau"), "", 12.345),
    (("a", "bb"), 7, ("qd", "qdd", "tau"), "base", 0.0),
    (("j1", "j2", "j3"), 1, ("qd", "qdd", "tau"), "x", 1e6 + 0.5),
    (("j1", "j2", "j3"), 50, ("qd",), "odd_frame", 3.0),
    (("only",), 20, (), "", 7.25),
    (("abc", "de", "f", "ghij", "k", "lm", "nopqr"), 33, ("tau",), "seven", 2.000000001),
]


@pytest.mark.parametrize("names,k,fields,frame_id,stamp", CASES)
def test_bytes_equal_rclpy_serialization(names, k, fields, frame_id, stamp):
    """The same message, and the same bytes outside the alignment padding (rclpy leaves the
    padding uninitialized, this writes zeros) up to the end of the message (rclpy's buffer can
    hold unused bytes after it)."""
    ref = reference(names, k, fields)
    ours, theirs = reference_to_cdr(ref, stamp, frame_id), rclpy_bytes(ref, stamp, frame_id)
    assert len(ours) <= len(theirs)
    assert deserialize_message(ours, JointTrajectory) == deserialize_message(theirs,
                                                                              JointTrajectory)
    differ = [i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b]
    assert all(ours[i] == 0 for i in differ), f"non-padding bytes differ at {differ[:10]}"


@pytest.mark.parametrize("names,k,fields,frame_id,stamp", CASES)
def test_read_back_equals_msg_to_reference(names, k, fields, frame_id, stamp):
    ref = reference(names, k, fields, seed=1)
    data = rclpy_bytes(ref, stamp, frame_id)
    got, got_stamp = cdr_to_reference(data)
    if set(fields) == {"qd", "qdd", "tau"}:  # what the planner sends: the numpy path reads it
        assert _read_regular(data) is not None
    msg = deserialize_message(data, JointTrajectory)
    want = msg_to_reference(msg)
    assert got.joint_names == want.joint_names
    assert got_stamp == time_to_seconds(msg.header.stamp)
    for f in FIELDS:
        a, b = getattr(got, f), getattr(want, f)
        assert (a is None) == (b is None), f
        if a is not None:
            assert a.shape == b.shape and np.array_equal(a, b), f


def _irregular_messages():
    names = ("a", "b")
    ref = reference(names, 5)
    short = reference_to_msg(ref)
    short.points[3].positions = [1.0]
    missing = reference_to_msg(ref)
    missing.points[2].velocities = []
    empty = reference_to_msg(ref)
    empty.points = []
    no_names = reference_to_msg(ref)
    no_names.joint_names = []
    no_positions = reference_to_msg(reference(names, 3))
    for p in no_positions.points:
        p.positions = []
    return [short, missing, empty, no_names, no_positions]


@pytest.mark.parametrize("msg", _irregular_messages())
def test_irregular_messages_give_msg_to_reference_errors(msg):
    with pytest.raises(ReferenceError) as expected:
        msg_to_reference(msg)
    with pytest.raises(ReferenceError) as got:
        cdr_to_reference(serialize_message(msg))
    assert str(got.value) == str(expected.value)


def test_planned_reference_times_come_back_bit_for_bit():
    """A reference made by JointReference.from_samples (whole nanoseconds) reads back with the
    very same times, from the CDR bytes and from rclpy's message: the nodes run and learn from
    the reference the offline loop has."""
    from robot_path.time_law import SampledTrajectory

    rng = np.random.default_rng(3)
    k, n = 3000, 6
    t = np.cumsum(rng.uniform(1e-4, 2e-3, k)) + 1234.5  # not whole nanoseconds before
    q = rng.normal(size=(k, n))
    ref = JointReference.from_samples(tuple(f"j{i}" for i in range(n)),
                                      SampledTrajectory(t=t, s=np.zeros(k), q=q, qd=q, qdd=q,
                                                        effort=q))
    assert not np.array_equal(ref.t, t)
    got, _ = cdr_to_reference(reference_to_cdr(ref, 17.25))
    assert np.array_equal(got.t, ref.t)
    assert np.array_equal(msg_to_reference(reference_to_msg(ref)).t, ref.t)
