"""Fixtures of the recording tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from ilc_recording.bag_qos import TopicQos
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)


def _rosbags_qos(q: TopicQos) -> Qos:
    def t(ns: int) -> QosTime:
        return QosTime(*divmod(ns, 1_000_000_000))

    return Qos(QosHistory[q.history.upper()], q.depth, QosReliability[q.reliability.upper()],
               QosDurability[q.durability.upper()], t(q.deadline_ns), t(q.lifespan_ns),
               QosLiveliness[q.liveliness.upper()], t(q.liveliness_lease_duration_ns),
               q.avoid_ros_namespace_conventions)


@pytest.fixture
def rosbags_qos() -> Callable[[TopicQos], Qos]:
    """The rosbags record of an offered QoS (what a bag written by rosbags holds)."""
    return _rosbags_qos
