"""The actions every node protocol shares: plain data, no ROS.

A protocol (the planner's, the learner's, the simulator's, the recorder's run router) answers an
event with actions its node carries out in order; :class:`Log` and :class:`Report` are the two
kinds they all have. The protocols define their other actions themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True)
class Log:
    """A line for the log only (``level``: "info", "warn" or "error")."""

    level: str
    text: str


@dataclass(frozen=True)
class Report:
    """A status on ``/diagnostics`` at ``level`` ("ok", "warn" or "error"; the node logs a
    "warn" or "error" one as it publishes it) with ``values``, stamped ``stamp`` (s on the
    protocol's clock; None: the node's clock when it publishes)."""

    level: str
    message: str
    values: dict[str, Any] = field(default_factory=dict)
    stamp: float | None = None


class LineLogger(Protocol):
    """What :func:`write_log` writes to: an rclpy logger (``node.get_logger()``)."""

    def error(self, message: str) -> object: ...
    def warning(self, message: str) -> object: ...
    def info(self, message: str) -> object: ...


def write_log(logger: LineLogger, line: Log) -> None:
    """Write ``line`` to ``logger`` at its level (rclpy allows one severity per call site, hence
    one call each)."""
    if line.level == "error":
        logger.error(line.text)
    elif line.level == "warn":
        logger.warning(line.text)
    else:
        logger.info(line.text)
