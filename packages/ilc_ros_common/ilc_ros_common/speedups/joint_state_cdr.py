"""Joint states and ``/clock`` as CDR bytes, written and read with numpy (one message per sample).

The simulator publishes one ``sensor_msgs/JointState`` per controller sample (500-1000 per
second of motion); an rclpy message object per sample, converted and serialized by rclpy, costs
tens of microseconds each. For fixed joint names the serialized message is one template in
which only the stamp and the three arrays change:
:class:`JointStateCdr` writes a whole batch of samples into a ``(samples, bytes)`` array at once
(:meth:`JointStateCdr.encode`) and reads a message back from fixed offsets
(:meth:`JointStateCdr.decode`). The bytes are the ones ``serialize_message(joint_state_msg(...))``
gives (XCDR1 little endian, as rmw_fastrtps sends them, with zero alignment padding; checked by
the tests against rclpy). A message that does not fit the template (other joint names or frame,
arrays of another size, big endian) is left to rclpy (``decode`` returns None).

Offsets are relative to the CDR payload, after the 4-byte encapsulation header (see
:mod:`ilc_ros_common.speedups.trajectory_cdr`).
"""

from __future__ import annotations

import struct
import sys
from array import array
from collections.abc import Sequence

import numpy as np
from robot_path.stamps import (
    from_ns_int,
    ns_from_sec_nanosec_int,
    ns_int,
    sec_nanosec,
    sec_nanosec_int,
)

from ilc_ros_common.speedups.cdr_header import CDR_LE as _HEADER_LE
from ilc_ros_common.speedups.cdr_header import align as _align

_LITTLE_ENDIAN_HOST = sys.byteorder == "little"  # array('d') holds native doubles


def _pad(out: bytearray, pad: list[bool], size: int) -> None:
    """Align ``out`` to ``size`` with zero bytes, marked as padding in ``pad``."""
    k = _align(len(out), size) - len(out)
    out += b"\x00" * k
    pad += [True] * k


def _put(out: bytearray, pad: list[bool], raw: bytes) -> None:
    out += raw
    pad += [False] * len(raw)


def _string(out: bytearray, pad: list[bool], text: str) -> None:
    raw = text.encode() + b"\x00"
    _pad(out, pad, 4)
    _put(out, pad, struct.pack("<I", len(raw)) + raw)


class JointStateCdr:
    """The serialized ``JointState`` of joints ``names`` (in this order) and ``frame_id``:
    position rad, velocity rad/s, effort N m, ``header.stamp`` s."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        self.names = tuple(names)
        self.n = n = len(self.names)
        out, pad = bytearray(), []
        _put(out, pad, bytes(8))  # header.stamp, written per sample
        _string(out, pad, frame_id)
        _pad(out, pad, 4)
        _put(out, pad, struct.pack("<I", n))
        for name in self.names:
            _string(out, pad, name)
        data_at = []
        for _ in range(3):  # position, velocity, effort: uint32 count, then n doubles
            _pad(out, pad, 4)
            _put(out, pad, struct.pack("<I", n))
            if n:  # the doubles of an empty sequence are not aligned
                _pad(out, pad, 8)
            data_at.append(len(out))
            out += bytes(8 * n)
            pad += [True] * (8 * n)  # not compared: the values
        self.size = len(out)  # payload bytes of one message
        self._template = np.frombuffer(bytes(out), dtype=np.uint8)
        self._data_at = tuple(data_at)
        # The bytes after the stamp that are neither padding nor values (frame, names, counts)
        # identify a message that fits: runs [a, b) of payload offsets.
        runs, a = [], None
        for i in range(8, self.size + 1):
            fixed = i < self.size and not pad[i]
            if fixed and a is None:
                a = i
            elif not fixed and a is not None:
                runs.append((4 + a, 4 + i, bytes(out[a:i])))
                a = None
        self._fixed = tuple(runs)

    def encode(self, stamps_ns: np.ndarray, q: np.ndarray, qd: np.ndarray, effort: np.ndarray
               ) -> np.ndarray:
        """``(K, 4 + size)`` uint8 rows, row k the serialized message of sample k (stamps
        ``(K,)`` in whole nanoseconds, ``int64``; the others ``(K, n)``); ``bytes(row)`` is what
        ``Publisher.publish`` takes."""
        stamps = np.atleast_1d(np.asarray(stamps_ns, dtype=np.int64))
        k = stamps.size
        buf = np.empty((k, 4 + self.size), dtype=np.uint8)
        buf[:, :4] = np.frombuffer(_HEADER_LE, dtype=np.uint8)
        buf[:, 4:] = self._template
        payload = buf[:, 4:]
        sec, nanosec = sec_nanosec(stamps)
        payload[:, 0:4] = sec.astype("<i4").view(np.uint8).reshape(k, 4)
        payload[:, 4:8] = nanosec.astype("<u4").view(np.uint8).reshape(k, 4)
        for at, values in zip(self._data_at, (q, qd, effort)):
            arr = np.ascontiguousarray(np.asarray(values, dtype="<f8").reshape(k, self.n))
            payload[:, at:at + 8 * self.n] = arr.view(np.uint8).reshape(k, 8 * self.n)
        return buf

    def decode(self, data: bytes) -> tuple[float, array, array, array] | None:
        """``(stamp s, position, velocity, effort)`` of a serialized JointState that fits the
        template (same names and frame, one value per joint in each array), else None
        (deserialize it with rclpy). The arrays are ``array('d')``, as rclpy's messages hold
        them (the same memory per sample)."""
        if len(data) < 4 + self.size or data[:4] != _HEADER_LE or not _LITTLE_ENDIAN_HOST:
            return None
        for a, b, raw in self._fixed:
            if data[a:b] != raw:
                return None
        sec, nanosec = struct.unpack_from("<iI", data, 4)
        w = 8 * self.n
        p, v, e = (array("d", data[4 + at:4 + at + w]) for at in self._data_at)
        return from_ns_int(ns_from_sec_nanosec_int(sec, nanosec)), p, v, e


def clock_cdr(t_s: float) -> bytes:
    """The serialized ``rosgraph_msgs/Clock`` of sim time ``t_s`` (s, to the nanosecond)."""
    return _HEADER_LE + struct.pack("<iI", *sec_nanosec_int(ns_int(t_s)))
