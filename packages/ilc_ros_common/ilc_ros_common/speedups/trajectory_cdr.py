"""The reference as CDR bytes, written and read with numpy (thousands of points per message).

A reference is one ``trajectory_msgs/JointTrajectory`` point per controller sample: as Python
message objects, building and serializing it, and deserializing and converting it, costs tens of
milliseconds on every iteration's critical path. :func:`reference_to_cdr` writes the bytes
that ``serialize_message(reference_to_msg(ref))`` gives (XCDR1 little endian, as rmw_fastrtps
sends them: the same bytes except the alignment padding, zero here and unspecified there, and
rclpy's unused bytes after the end; checked by the tests), and :func:`cdr_to_reference` reads
them back. A message whose points do not all carry the same
fields with one value per joint is read by rclpy and ``conversions.msg_to_reference``, so its
errors are the same as rclpy's path gives (offsets: :mod:`.cdr_header`).
"""

from __future__ import annotations

import struct

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from robot_path.reference import JointReference
from robot_path.stamps import (
    from_ns,
    from_ns_int,
    ns_from_sec_nanosec,
    ns_from_sec_nanosec_int,
    ns_int,
    sec_nanosec,
    sec_nanosec_int,
    to_ns,
)
from trajectory_msgs.msg import JointTrajectory

from ilc_ros_common.conversions import msg_to_reference, reference_to_msg, time_to_seconds
from ilc_ros_common.speedups.cdr_header import CDR_LE as _HEADER_LE
from ilc_ros_common.speedups.cdr_header import align as _align

_FIELDS = ("positions", "velocities", "accelerations", "effort")


def _point_layout(offset: int, counts: tuple[int, ...]) -> tuple[list[tuple[int, int]], int, int]:
    """Layout of one point starting at payload ``offset``: ``[(count offset, data offset)]``
    per field, the time_from_start offset and the end offset."""
    fields = []
    o = offset
    for c in counts:
        o = _align(o, 4)
        count_at = o
        o += 4
        if c:  # the doubles of an empty sequence are not aligned
            o = _align(o, 8)
        fields.append((count_at, o))
        o += 8 * c
    o = _align(o, 4)
    return fields, o, o + 8


class _Layout:
    """Where every point's fields lie: point 0 alone, points 1.. periodic with stride ``size``
    (True in :attr:`regular`) when the alignment repeats, which it does for equal counts."""

    def __init__(self, start: int, counts: tuple[int, ...], k: int) -> None:
        self.first = _point_layout(start, counts)
        o1 = self.first[2]
        self.rest = _point_layout(o1, counts)
        self.size = self.rest[2] - o1
        shifted = _point_layout(o1 + self.size, counts)
        self.regular = (
            [(a - self.size, b - self.size) for a, b in shifted[0]] == self.rest[0]
            and shifted[1] - self.size == self.rest[1])
        self.end = o1 + self.size * (k - 1) if k > 0 else start


def _strings(names: list[str], out: bytearray) -> None:
    for name in names:
        raw = name.encode() + b"\x00"
        out += b"\x00" * (_align(len(out), 4) - len(out))
        out += struct.pack("<I", len(raw)) + raw


def _view(buf: np.ndarray, offset: int, stride: int, dtype: str, shape: tuple[int, ...]
          ) -> np.ndarray:
    """Strided view of ``buf`` (uint8, payload) at ``offset``: one row per point."""
    if shape[0] == 0:  # a one-point reference: nothing after point 0
        return np.empty(shape, dtype=dtype)
    strides = (stride, 8) if len(shape) == 2 else (stride,)
    return np.ndarray(shape, dtype=dtype, buffer=buf.data, offset=offset, strides=strides)


def reference_to_cdr(ref: JointReference, stamp_s: float = 0.0, frame_id: str = "") -> bytes:
    """The serialized JointTrajectory of ``ref`` with ``header.stamp`` = ``stamp_s`` (s)."""
    arrays = [getattr(ref, f) for f in _FIELDS]
    k, n = ref.t.size, len(ref.joint_names)
    counts = tuple(0 if a is None else n for a in arrays)
    stamp_sec, stamp_nanosec = sec_nanosec_int(ns_int(stamp_s))
    head = bytearray(struct.pack("<iI", stamp_sec, stamp_nanosec))
    _strings([frame_id], head)
    head += b"\x00" * (_align(len(head), 4) - len(head))
    head += struct.pack("<I", len(ref.joint_names))
    _strings(list(ref.joint_names), head)
    head += b"\x00" * (_align(len(head), 4) - len(head))
    head += struct.pack("<I", k)
    lay = _Layout(len(head), counts, k)
    if k == 0 or not lay.regular:
        msg = reference_to_msg(ref, frame_id)
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_sec, stamp_nanosec
        return serialize_message(msg)
    buf = np.zeros(lay.end, dtype=np.uint8)
    buf[:len(head)] = np.frombuffer(bytes(head), dtype=np.uint8)
    sec, nanosec = sec_nanosec(to_ns(ref.t))
    (fields0, dur0, _), (fields, dur, _) = lay.first, lay.rest
    for (c0, d0), (c1, d1), c, a in zip(fields0, fields, counts, arrays):
        buf[c0:c0 + 4] = np.frombuffer(struct.pack("<I", c), dtype=np.uint8)
        _view(buf, c1, lay.size, "<u4", (k - 1,))[:] = c
        if c:
            a = np.asarray(a, dtype=float)
            buf[d0:d0 + 8 * c] = np.frombuffer(a[0].astype("<f8").tobytes(), dtype=np.uint8)
            _view(buf, d1, lay.size, "<f8", (k - 1, c))[:] = a[1:]
    buf[dur0:dur0 + 8] = np.frombuffer(struct.pack("<iI", int(sec[0]), int(nanosec[0])),
                                       dtype=np.uint8)
    _view(buf, dur, lay.size, "<i4", (k - 1,))[:] = sec[1:]
    _view(buf, dur + 4, lay.size, "<u4", (k - 1,))[:] = nanosec[1:]
    return _HEADER_LE + buf.tobytes()


def _read_strings(data: bytes, o: int, count: int) -> tuple[list[str], int]:
    out = []
    for _ in range(count):
        o = _align(o, 4)
        (length,) = struct.unpack_from("<I", data, o)
        out.append(data[o + 4:o + 4 + length - 1].decode())
        o += 4 + length
    return out, o


def cdr_to_reference(data: bytes) -> tuple[JointReference, float]:
    """``(reference, header.stamp s)`` of a serialized JointTrajectory; raises
    ``robot_path.reference.ReferenceError`` as :func:`msg_to_reference` does."""
    fast = _read_regular(data)
    if fast is not None:
        return fast
    msg = deserialize_message(data, JointTrajectory)
    return msg_to_reference(msg), time_to_seconds(msg.header.stamp)


def _read_regular(data: bytes) -> tuple[JointReference, float] | None:
    """The fast path: None unless every point has the same fields, one value per joint."""
    if bytes(data[:4]) != _HEADER_LE:
        return None
    payload = memoryview(data)[4:]
    raw = payload.tobytes()
    try:
        sec, nanosec = struct.unpack_from("<iI", raw, 0)
        _, o = _read_strings(raw, 8, 1)
        o = _align(o, 4)
        (n_names,) = struct.unpack_from("<I", raw, o)
        names, o = _read_strings(raw, o + 4, n_names)
        o = _align(o, 4)
        (k,) = struct.unpack_from("<I", raw, o)
        o += 4
        if k == 0 or n_names == 0:
            return None
        counts, p = [], o
        for _ in _FIELDS:  # point 0's counts
            p = _align(p, 4)
            (c,) = struct.unpack_from("<I", raw, p)
            p += 4
            if c:
                p = _align(p, 8) + 8 * c
            counts.append(c)
    except (struct.error, UnicodeDecodeError):
        return None
    counts_t = tuple(counts)
    if counts_t[0] != n_names or any(c not in (0, n_names) for c in counts_t):
        return None
    lay = _Layout(o, counts_t, k)
    if not lay.regular or lay.end > len(raw):  # rclpy may send bytes after the end
        return None
    buf = np.frombuffer(raw, dtype=np.uint8)
    (fields0, dur0, _), (fields, dur, _) = lay.first, lay.rest
    arrays: list[np.ndarray | None] = []
    for (_c0, d0), (c1, d1), c in zip(fields0, fields, counts_t):
        if np.any(_view(buf, c1, lay.size, "<u4", (k - 1,)) != c):
            return None
        if not c:
            arrays.append(None)
            continue
        a = np.empty((k, c))
        a[0] = np.frombuffer(raw, dtype="<f8", count=c, offset=d0)
        a[1:] = _view(buf, d1, lay.size, "<f8", (k - 1, c))
        arrays.append(a)
    secs = np.empty(k, dtype=np.int64)
    nsecs = np.empty(k, dtype=np.int64)
    secs[0], nsecs[0] = struct.unpack_from("<iI", raw, dur0)
    secs[1:] = _view(buf, dur, lay.size, "<i4", (k - 1,))
    nsecs[1:] = _view(buf, dur + 4, lay.size, "<u4", (k - 1,))
    t = from_ns(ns_from_sec_nanosec(secs, nsecs))  # as JointReference.from_samples has them
    ref = JointReference(tuple(names), t, arrays[0], arrays[1], arrays[2], effort=arrays[3])
    return ref, from_ns_int(ns_from_sec_nanosec_int(sec, nanosec))
