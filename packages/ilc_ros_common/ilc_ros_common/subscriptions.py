"""Subscriptions that keep up with a 1 kHz stream: one executor wake-up takes a batch.

rclpy's executor takes one message per wait (a fraction of a millisecond of Python each), so a
subscriber of the simulator's joint states would fall behind it. :func:`subscribe_draining` hands
``callback`` the message that woke the executor and then the ones already queued, in order, each
as a normal callback would get it (same message objects, or CDR bytes with ``raw``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

#: Messages taken per wake-up at most, so that timers and other subscriptions still get turns.
MAX_BATCH = 500


def subscribe_draining(node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                       qos: QoSProfile, *, raw: bool = False,
                       max_batch: int = MAX_BATCH) -> Subscription:
    """``node.create_subscription`` whose callback also takes up to ``max_batch - 1`` messages
    already waiting in the subscription's queue (same delivery order and content)."""
    sub: Subscription | None = None

    def on_message(msg: Any) -> None:
        callback(msg)
        handle = sub.handle
        for _ in range(max_batch - 1):
            with handle:
                taken = handle.take_message(msg_type, raw)
            if taken is None:
                return
            callback(taken[0])

    sub = node.create_subscription(msg_type, topic, on_message, qos, raw=raw)
    return sub
