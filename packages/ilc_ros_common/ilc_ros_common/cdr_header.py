"""The ``std_msgs/Header`` at the start of a serialized (CDR) message, read without
deserializing it: routing and run identity need the stamp and frame of large messages (1 kHz
joint states, references of thousands of points) at the cost of a few bytes.
"""

from __future__ import annotations

import struct

_CDR_ENDIAN = {b"\x00\x00": ">", b"\x00\x01": "<"}  # CDR_BE, CDR_LE encapsulation ids


def cdr_stamp_ns(data: bytes) -> int | None:
    """Time (ns) in the first field of a CDR message whose first field is a
    ``builtin_interfaces/Time`` (any message starting with a ``std_msgs/Header``, and
    ``rosgraph_msgs/Clock``); None if the bytes are not CDR or too short."""
    endian = _CDR_ENDIAN.get(bytes(data[:2]))
    if endian is None or len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from(f"{endian}iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def cdr_frame_id(data: bytes) -> str:
    """``header.frame_id`` of a CDR message starting with a ``std_msgs/Header`` ('' if the
    bytes are not CDR or too short)."""
    endian = _CDR_ENDIAN.get(bytes(data[:2]))
    if endian is None or len(data) < 16:
        return ""
    (n,) = struct.unpack_from(f"{endian}I", data, 12)
    raw = bytes(data[16:16 + n])
    return raw.rstrip(b"\x00").decode("utf-8", "replace") if len(raw) == n else ""
