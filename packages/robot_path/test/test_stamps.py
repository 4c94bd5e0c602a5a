"""stamps: times in whole nanoseconds, and times since a start that do not depend on the start."""

from __future__ import annotations

import numpy as np
from robot_path.reference import JointReference
from robot_path.stamps import NS_PER_S, from_ns, ns_from_sec_nanosec, sec_nanosec, since_ns, to_ns
from robot_path.time_law import SampledTrajectory

#: The largest sim time the exact recovery is documented for, s.
LIMIT_S = 2**21


def decoded(ns: np.ndarray) -> np.ndarray:
    """Float seconds of stamps ``ns`` as a decoder of ``(sec, nanosec)`` computes them."""
    return ns // NS_PER_S + (ns % NS_PER_S) * 1e-9


def test_to_ns_recovers_decoded_stamps_exactly():
    rng = np.random.default_rng(0)
    ns = rng.integers(0, LIMIT_S * NS_PER_S, 200_000)
    np.testing.assert_array_equal(to_ns(decoded(ns)), ns)
    np.testing.assert_array_equal(to_ns(from_ns(ns)), ns)
    assert to_ns(0.5e-9) == 0 and to_ns(1.5e-9) == 2  # half to even, as seconds_to_time


def test_sec_nanosec_splits_as_a_time_message_holds_it():
    ns = np.array([0, 1, NS_PER_S, 12 * NS_PER_S + 345, -1])
    sec, nanosec = sec_nanosec(ns)
    assert sec.tolist() == [0, 0, 1, 12, -1]
    assert nanosec.tolist() == [0, 1, 0, 345, NS_PER_S - 1]  # 0 <= nanosec < 1e9
    np.testing.assert_array_equal(ns_from_sec_nanosec(sec, nanosec), ns)


def test_time_since_start_does_not_depend_on_the_start():
    """What the learner computes from a stamped stream (stamp = start + time since it, added in
    nanoseconds by the simulator) equals what the offline loop has, ``from_ns(since)``, for
    every start; float subtraction does not."""
    rng = np.random.default_rng(1)
    since = rng.integers(0, 4 * NS_PER_S, 5000)  # a few seconds of samples
    want = from_ns(since)
    float_differs = False
    for start in rng.integers(0, LIMIT_S * NS_PER_S, 40):
        stamps, start_s = decoded(start + since), decoded(np.int64(start))
        got = since_ns(stamps, start_s)
        np.testing.assert_array_equal(got, want)
        float_differs |= not np.array_equal(stamps - start_s, want)
    assert float_differs  # the reason for this module


def test_reference_times_are_whole_nanoseconds():
    t = np.cumsum(np.full(2001, 1.0 / 3.0e3))
    z = np.zeros((t.size, 2))
    samples = SampledTrajectory(t=t, s=np.linspace(0.0, 1.0, t.size), q=z, qd=z, qdd=z, effort=z)
    ref = JointReference.from_samples(("a", "b"), samples)
    np.testing.assert_array_equal(ref.t, from_ns(to_ns(t)))
    assert np.abs(ref.t - t).max() <= 0.5e-9
    assert not np.array_equal(ref.t, t)  # 1/3 ms steps are not whole nanoseconds
