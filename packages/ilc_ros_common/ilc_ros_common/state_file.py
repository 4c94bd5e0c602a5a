"""A node's persisted state: one ROS message, CDR-serialized, written atomically.

The learner keeps its last correction, the planner the correction it planned from, the simulator
its simulated time (``rosgraph_msgs/Clock``), each in the file named by its ``*.state_file``
parameter; a restarted node (or ``ilc-experiment --resume``) starts from it. The file is written
to ``<name>.tmp``, synced and renamed, so a SIGKILL leaves the old or the new state, never a torn
one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message


class StateFileError(ValueError):
    """A state file that cannot be read as the expected message."""


def save_state(path: str | Path, msg: Any) -> None:
    """Write ``msg`` to ``path`` atomically (raises OSError)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(serialize_message(msg))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_state(path: str | Path, msg_type: type) -> Any | None:
    """The message in ``path`` (None if there is no file); raises StateFileError."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        return deserialize_message(path.read_bytes(), msg_type)
    except Exception as e:  # rclpy raises a plain exception on bad CDR
        raise StateFileError(f"{path} does not hold a {msg_type.__name__}: {e}") from None
