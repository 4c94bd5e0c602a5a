"""``tf2_msgs/msg/TFMessage``, ``nav_msgs/msg/Path`` and ``std_msgs/msg/String`` as CDR bytes
for recordings.

tf2_msgs has no Python wheel for rclpy here, so its messages are built and serialized with the
``rosbags`` type store (the Jazzy definitions), which also gives the full ``ros2msg`` schema text
an MCAP channel needs and the type's RIHS01 hash. The bytes are what a ``robot_state_publisher``
would publish: one ``TransformStamped`` per link, ``header.frame_id`` = the parent link.
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

from rosbags.typesys import Stores, get_typestore

if TYPE_CHECKING:
    from robot_path.link_frames import LinkTransform

TF_TYPE = "tf2_msgs/msg/TFMessage"
STRING_TYPE = "std_msgs/msg/String"
PATH_TYPE = "nav_msgs/msg/Path"


@cache
def _store():
    return get_typestore(Stores.ROS2_JAZZY)


def store_has(type_name: str) -> bool:
    """True if the type store knows ``pkg/msg/Type``."""
    return type_name in _store().types


@cache
def schema_text(type_name: str) -> str:
    """The full ``ros2msg`` definition of ``type_name`` (with its dependencies)."""
    return _store().generate_msgdef(type_name, ros_version=2)[0]


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of ``type_name`` (what rosbag2 writes as ``topic_type_hash``)."""
    return _store().hash_rihs01(type_name)


def _time(stamp_ns: int):
    return _store().types["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                          nanosec=stamp_ns % 1_000_000_000)


def path_message(frame_id: str, stamps_ns, positions, rotations) -> bytes:
    """CDR bytes of a Path in ``frame_id``: one PoseStamped per stamp (ns), position (3,) m and
    rotation (x, y, z, w); the header stamped as the first pose."""
    ts = _store()
    types = ts.types
    header, point = types["std_msgs/msg/Header"], types["geometry_msgs/msg/Point"]
    quat, pose = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Pose"]
    out = []
    for stamp, p, r in zip(stamps_ns, positions, rotations, strict=True):
        out.append(types["geometry_msgs/msg/PoseStamped"](
            header=header(stamp=_time(int(stamp)), frame_id=frame_id),
            pose=pose(position=point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                      orientation=quat(x=float(r[0]), y=float(r[1]), z=float(r[2]),
                                       w=float(r[3])))))
    first = int(stamps_ns[0]) if out else 0
    msg = types[PATH_TYPE](header=header(stamp=_time(first), frame_id=frame_id), poses=out)
    return bytes(ts.serialize_cdr(msg, PATH_TYPE))


def tf_message(stamp_ns: int, transforms: list[LinkTransform]) -> bytes:
    """CDR bytes of a TFMessage with ``transforms`` stamped ``stamp_ns`` (ns)."""
    ts = _store()
    types = ts.types
    stamp = _time(stamp_ns)
    vec, quat = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    out = []
    for t in transforms:
        x, y, z = (float(v) for v in t.translation)
        qx, qy, qz, qw = (float(v) for v in t.rotation)
        out.append(types["geometry_msgs/msg/TransformStamped"](
            header=types["std_msgs/msg/Header"](stamp=stamp, frame_id=t.parent),
            child_frame_id=t.child,
            transform=types["geometry_msgs/msg/Transform"](
                translation=vec(x=x, y=y, z=z), rotation=quat(x=qx, y=qy, z=qz, w=qw))))
    return bytes(ts.serialize_cdr(types[TF_TYPE](transforms=out), TF_TYPE))


def string_message(text: str) -> bytes:
    """CDR bytes of a std_msgs/String."""
    ts = _store()
    return bytes(ts.serialize_cdr(ts.types[STRING_TYPE](data=text), STRING_TYPE))
