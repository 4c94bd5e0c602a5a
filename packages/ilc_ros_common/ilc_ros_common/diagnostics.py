"""Diagnostics on the wire: one ``diagnostic_msgs/DiagnosticStatus`` per report (imports
messages; :class:`Reporter` takes an rclpy node but imports no rclpy).

:func:`diagnostic_msg` builds a report (figures as key/values), :func:`diagnostic_values` and
:func:`diagnostic_level` read one back; :class:`Reporter` is how a node reports: it logs a
warning or an error, publishes the status on ``/diagnostics`` and, with the profile on
(:mod:`ilc_ros_common.speedups.profile`), the iteration's wall-time figures beside it. Status
names and keys: :mod:`ilc_ros_common.diagnostics_contract`.
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from robot_path.stamps import ns_int, sec_nanosec_int

from ilc_ros_common.diagnostics_contract import ITERATION_KEY
from ilc_ros_common.speedups.profile import PROFILE, PROFILE_TOPIC

LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN,
          "error": DiagnosticStatus.ERROR, "stale": DiagnosticStatus.STALE}


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(float(v)) if math.isfinite(v) else str(float(v))
    return str(v)


def diagnostic_msg(stamp_s: float, name: str, hardware_id: str, level: str, message: str,
                   values: dict) -> DiagnosticArray:
    """DiagnosticArray with one status; ``values`` become KeyValue pairs (floats via repr)."""
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = sec_nanosec_int(ns_int(stamp_s))
    st = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """Key/value pairs of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


def diagnostic_level(level: bytes | int | DiagnosticStatus) -> int:
    """A DiagnosticStatus level as an int, 0 OK .. 3 STALE (rclpy gives it as 1-byte ``bytes``)."""
    lv = level.level if isinstance(level, DiagnosticStatus) else level
    return int.from_bytes(lv, "little") if isinstance(lv, bytes) else int(lv)


class Reporter:
    """Reports of one node under ``status`` (e.g. ``diagnostics_contract.SIM_STATUS``) with
    ``hardware_id`` (the robot's name), published by ``node`` on ``/diagnostics``."""

    def __init__(self, node: Any, status: str, hardware_id: str) -> None:
        self.node = node
        self.status = status
        self.hardware_id = hardware_id
        from ilc_ros_common.topics import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC

        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self._profile_pub = (node.create_publisher(DiagnosticArray, PROFILE_TOPIC, 10)
                             if PROFILE.enabled else None)

    def report(self, level: str, message: str, values: dict, stamp_s: float,
               status: str | None = None) -> None:
        """Publish a status (``level``: ``ok``, ``warn``, ``error``; ``values``: its figures;
        stamped ``stamp_s``, s) under the reporter's status name, or ``status``; a warning or
        an error is logged as well. An OK report of an iteration (``values`` has
        ``iteration``) under the reporter's own name carries the profile figures added since
        the previous report, on the profile topic."""
        # one call site per severity: rclpy refuses a second severity from the same line
        if level == "error":
            self.node.get_logger().error(message)
        elif level == "warn":
            self.node.get_logger().warn(message)
        name = self.status if status is None else status
        self._pub.publish(diagnostic_msg(stamp_s, name, self.hardware_id, level, message, values))
        if self._profile_pub is None or name != self.status:
            return
        figures = PROFILE.take()
        if level == "ok" and ITERATION_KEY in values:
            self._profile_pub.publish(diagnostic_msg(stamp_s, self.status, self.hardware_id,
                                                     "ok", "profile",
                                                     {ITERATION_KEY: values[ITERATION_KEY],
                                                      **figures}))
