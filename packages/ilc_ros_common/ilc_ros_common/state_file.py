"""A node's persisted state: ONE file of named ROS messages, CDR-serialized, written atomically.

Each node keeps one state file (its ``*.state_file`` parameter): the learner its last
``ModelCorrection`` and, in hybrid mode, the identification's normal equations; the planner the
correction it planned from; the simulator its simulated time (``rosgraph_msgs/Clock``). A
restarted node (or ``ilc-experiment --resume``) starts from it.

Format (little-endian)::

    b"ILCSTATE" | uint32 version (1) | uint32 entry count
    per entry: uint16 len + name (UTF-8) | uint16 len + type ``pkg/msg/Type`` |
               uint64 len + the message's CDR bytes (rclpy ``serialize_message``)

Entries are read back only as the type they were saved as: a file written for another type (or
by another node) is a :class:`StateFileError`, never a silently misread message. The file is
written to ``<name>.tmp``, synced and renamed, so a SIGKILL leaves the old or the new state,
never a torn one.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message

from ilc_ros_common.msg_types import type_name_of

MAGIC = b"ILCSTATE"
VERSION = 1
#: Entry name of a file holding a single message (:func:`save_state`, :func:`load_state`).
SINGLE = "state"
#: Entry names the nodes and ``ilc-experiment --resume`` share: the learning step a node holds
#: (``ilc_interfaces/msg/ModelCorrection``; the learner's and the planner's files) and the hybrid
#: identification's normal equations (``std_msgs/msg/Float64MultiArray``; the learner's file).
CORRECTION_ENTRY = "correction"
NORMAL_EQUATIONS_ENTRY = "normal_equations"
_HEAD = struct.Struct("<8sII")
_U16 = struct.Struct("<H")
_U64 = struct.Struct("<Q")


class StateFileError(ValueError):
    """A state file that cannot be read as the expected messages."""


def pack_entries(entries: Mapping[str, tuple[str, bytes]]) -> bytes:
    """The file content of ``{name: (type name, CDR bytes)}`` (see module docstring)."""
    out = [_HEAD.pack(MAGIC, VERSION, len(entries))]
    for name, (type_name, data) in entries.items():
        for text in (name, type_name):
            raw = text.encode()
            if not raw or len(raw) > 0xFFFF:
                raise ValueError(f"state entry name or type '{text}' must be 1..65535 bytes")
            out += [_U16.pack(len(raw)), raw]
        out += [_U64.pack(len(data)), data]
    return b"".join(out)


def _serialized(entries: Mapping[str, Any]) -> dict[str, tuple[str, bytes]]:
    return {name: (type_name_of(type(msg)), serialize_message(msg))
            for name, msg in entries.items()}


def decode_entries(data: bytes, where: str = "state file") -> dict[str, tuple[str, bytes]]:
    """``{name: (type name, CDR bytes)}`` of a state file's content; raises StateFileError."""
    if len(data) < _HEAD.size:
        raise StateFileError(f"{where} is too short to be a state file ({len(data)} bytes)")
    magic, version, count = _HEAD.unpack_from(data)
    if magic != MAGIC:
        raise StateFileError(f"{where} is not a state file (no {MAGIC.decode()} header)")
    if version != VERSION:
        raise StateFileError(f"{where} has state file version {version}, this reads {VERSION}")
    pos, out = _HEAD.size, {}
    try:
        for _ in range(count):
            texts = []
            for _field in ("name", "type"):
                (n,) = _U16.unpack_from(data, pos)
                texts.append(data[pos + 2:pos + 2 + n].decode())
                pos += 2 + n
            (n,) = _U64.unpack_from(data, pos)
            if pos + 8 + n > len(data):
                raise StateFileError(f"{where} is truncated in entry '{texts[0]}'")
            out[texts[0]] = (texts[1], data[pos + 8:pos + 8 + n])
            pos += 8 + n
    except (struct.error, UnicodeDecodeError) as e:
        raise StateFileError(f"{where} is truncated or corrupt ({e})") from None
    if pos != len(data):
        raise StateFileError(f"{where} has {len(data) - pos} bytes after its {count} entries")
    return out


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through ``<name>.tmp``, synced and renamed (raises OSError)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_states(path: str | Path, entries: Mapping[str, Any]) -> None:
    """Write the named messages ``entries`` to ``path`` atomically, replacing the file."""
    write_atomic(path, pack_entries(_serialized(entries)))


def update_states(path: str | Path, entries: Mapping[str, Any]) -> None:
    """Replace or add the named messages ``entries`` in ``path`` atomically and keep its other
    entries as they are (their bytes, whatever their type); creates the file if there is none.
    Raises StateFileError on a bad existing file."""
    path = Path(path)
    kept = decode_entries(path.read_bytes(), str(path)) if path.is_file() else {}
    write_atomic(path, pack_entries({**kept, **_serialized(entries)}))


def load_states(path: str | Path, types: Mapping[str, type]) -> dict[str, Any] | None:
    """The messages of ``path`` named in ``types`` (name -> message class), each deserialized
    as that class; names the file does not hold are left out, entries not asked for ignored.
    None if there is no file; raises StateFileError on a bad file or an entry of another type."""
    path = Path(path)
    if not path.is_file():
        return None
    found = decode_entries(path.read_bytes(), str(path))
    out = {}
    for name, cls in types.items():
        if name not in found:
            continue
        type_name, data = found[name]
        if type_name != type_name_of(cls):
            raise StateFileError(f"{path} holds '{name}' as a {type_name}, not a "
                                 f"{type_name_of(cls)}")
        try:
            out[name] = deserialize_message(data, cls)
        except Exception as e:  # rclpy raises a plain exception on bad CDR
            raise StateFileError(f"{path}: '{name}' does not deserialize as {type_name}: "
                                 f"{e}") from None
    return out


def save_state(path: str | Path, msg: Any) -> None:
    """Write a file holding the single message ``msg`` atomically (raises OSError)."""
    save_states(path, {SINGLE: msg})


def load_state(path: str | Path, msg_type: type) -> Any | None:
    """The single message of a file written by :func:`save_state` (None if there is no file);
    raises StateFileError."""
    found = load_states(path, {SINGLE: msg_type})
    if found is None:
        return None
    if SINGLE not in found:
        raise StateFileError(f"{path} holds no single {msg_type.__name__} (entry '{SINGLE}')")
    return found[SINGLE]
