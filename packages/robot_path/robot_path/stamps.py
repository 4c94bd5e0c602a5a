"""Stamps as a message holds them: whole nanoseconds (pure, no ROS import).

A ``builtin_interfaces/Time`` is ``(sec, nanosec)``: a whole number of nanoseconds. The
simulator stamps each joint state with the run's start (the reference's ``header.stamp``) plus
the sample's time since that start, and the learner takes the run's times back as stamp minus
start. In float seconds the sum rounds differently for every start time: the learner would see
times a few 1e-10 s off the offline loop's, and the loop would carry that difference into every
later iteration until the two modes drift apart (docs/performance.md, "The same floats in both
modes"). In integer nanoseconds the sum and the difference are exact: a run's times since its
start are the same whatever the start, online and offline.

The float seconds ``t`` of a stamp below 2**21 s (24 days of sim time) give back its
nanoseconds exactly (:func:`to_ns`): their rounding error is far below 0.5 ns. Above that (a
robot stamping with system time, 1.8e9 s) a float second holds a stamp to about 0.2 us only,
and differences of stamps are as exact as those floats.
"""

from __future__ import annotations

import numpy as np

NS_PER_S = 1_000_000_000


def to_ns(t_s: float | np.ndarray) -> np.ndarray:
    """Whole nanoseconds of times ``t_s`` (s), rounded half to even, as ``int64``."""
    return np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)


def from_ns(ns: int | np.ndarray) -> np.ndarray:
    """Seconds (float) of whole nanoseconds ``ns``: the one conversion both loops use, so that
    equal nanoseconds give equal floats."""
    return np.asarray(ns, dtype=np.int64) * 1e-9


def sec_nanosec(ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(sec, nanosec)`` of whole nanoseconds ``ns`` (``int64``), as a ``builtin_interfaces``
    ``Time`` or ``Duration`` holds them (``0 <= nanosec < 1e9``)."""
    ns = np.asarray(ns, dtype=np.int64)
    return ns // NS_PER_S, ns % NS_PER_S


def ns_from_sec_nanosec(sec, nanosec) -> np.ndarray:
    """Whole nanoseconds (``int64``) of ``(sec, nanosec)`` pairs, the inverse of
    :func:`sec_nanosec`: what a decoder of ``Time`` or ``Duration`` fields gives
    :func:`from_ns`."""
    return np.asarray(sec, dtype=np.int64) * NS_PER_S + np.asarray(nanosec, dtype=np.int64)


def since_ns(stamps_s: np.ndarray, start_s: float) -> np.ndarray:
    """Times of stamps ``stamps_s`` since ``start_s`` (all s), taken in whole nanoseconds:
    ``from_ns(to_ns(stamps) - to_ns(start))``."""
    return from_ns(to_ns(stamps_s) - to_ns(start_s))


# The same conversions for one stamp, in Python ints (a message at a time, no numpy overhead);
# they give exactly what the array forms above give.

def ns_int(t_s: float) -> int:
    """Whole nanoseconds of ``t_s`` (s), rounded half to even, as :func:`to_ns`."""
    return round(float(t_s) * 1e9)


def from_ns_int(ns: int) -> float:
    """Seconds of whole nanoseconds ``ns``, as :func:`from_ns`."""
    return int(ns) * 1e-9


def sec_nanosec_int(ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of whole nanoseconds ``ns``, as :func:`sec_nanosec`."""
    return divmod(int(ns), NS_PER_S)


def ns_from_sec_nanosec_int(sec: int, nanosec: int) -> int:
    """Whole nanoseconds of ``(sec, nanosec)``, as :func:`ns_from_sec_nanosec`."""
    return int(sec) * NS_PER_S + int(nanosec)
