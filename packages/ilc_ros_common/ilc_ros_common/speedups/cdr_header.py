"""CDR basics of the fast paths, and the ``std_msgs/Header`` at the start of a serialized
message read without deserializing it (routing and run identity need the stamp and frame of
large messages at the cost of a few bytes).

Offsets are relative to the CDR payload, after the 4-byte encapsulation header: primitives are
aligned to their size, a sequence is a uint32 count and its elements, a string a uint32 length
(with the NUL) and its bytes.
"""

from __future__ import annotations

import struct

from robot_path.stamps import ns_from_sec_nanosec_int

#: Encapsulation header of little-endian CDR (XCDR1, as rmw_fastrtps sends it), no options.
CDR_LE = b"\x00\x01\x00\x00"
_CDR_ENDIAN = {b"\x00\x00": ">", b"\x00\x01": "<"}  # CDR_BE, CDR_LE encapsulation ids


def align(offset: int, size: int) -> int:
    """``offset`` rounded up to a multiple of ``size`` (bytes)."""
    return (offset + size - 1) // size * size


def cdr_stamp_ns(data: bytes) -> int | None:
    """Time (ns) in the first field of a CDR message whose first field is a
    ``builtin_interfaces/Time`` (any message starting with a ``std_msgs/Header``, and
    ``rosgraph_msgs/Clock``); None if the bytes are not CDR or too short."""
    endian = _CDR_ENDIAN.get(bytes(data[:2]))
    if endian is None or len(data) < 12:
        return None
    return ns_from_sec_nanosec_int(*struct.unpack_from(f"{endian}iI", data, 4))


def cdr_frame_id(data: bytes) -> str:
    """``header.frame_id`` of a CDR message starting with a ``std_msgs/Header`` ('' if the
    bytes are not CDR or too short)."""
    endian = _CDR_ENDIAN.get(bytes(data[:2]))
    if endian is None or len(data) < 16:
        return ""
    (n,) = struct.unpack_from(f"{endian}I", data, 12)
    raw = bytes(data[16:16 + n])
    return raw.rstrip(b"\x00").decode("utf-8", "replace") if len(raw) == n else ""
