"""Subscriptions that accept transient-local and volatile publishers alike.

A transient-local subscription rejects a volatile publisher (``ros2 topic pub``, MoveIt, a user's
node: "incompatible QoS"), a volatile one misses the message a transient-local publisher holds for
late joiners. :func:`create_open_subscription` makes both and delivers each distinct message
once: a message that came on both (same header stamp and frame, same size) is dropped the second
time.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile


def volatile_variant(qos: QoSProfile) -> QoSProfile:
    """``qos`` with volatile durability (matches volatile and transient-local publishers)."""
    return QoSProfile(history=qos.history, depth=qos.depth, reliability=qos.reliability,
                      durability=DurabilityPolicy.VOLATILE)


def _same(a: Any, b: Any) -> bool:
    ha, hb = getattr(a, "header", None), getattr(b, "header", None)
    if ha is not None and hb is not None and (ha.stamp != hb.stamp or ha.frame_id != hb.frame_id
                                              or len(getattr(a, "points", ()))
                                              != len(getattr(b, "points", ()))):
        return False  # cheap checks first: references are large
    return a == b


def create_open_subscription(node: Node, msg_type: type, topic: str,
                             callback: Callable[[Any], None], qos: QoSProfile,
                             remember: int = 8, raw: bool = False) -> list:
    """Subscribe ``topic`` with ``qos`` (transient local) and its volatile variant; ``callback``
    gets each message once: one that arrives on the other subscription equal to one of the last
    ``remember`` delivered is the same publication (a transient-local publisher matches both)
    and is dropped. Equal messages on one subscription (a publisher repeating itself) are all
    delivered. ``raw``: serialized messages (bytes), as ``create_subscription(raw=True)``.
    Returns both subscriptions."""
    seen: deque[list] = deque(maxlen=remember)  # [message, subscription index, paired]

    def deliver(index: int, msg: Any) -> None:
        for entry in seen:
            if entry[1] != index and not entry[2] and _same(entry[0], msg):
                entry[2] = True
                return
        seen.append([msg, index, False])
        callback(msg)

    if qos.durability == DurabilityPolicy.VOLATILE:
        return [node.create_subscription(msg_type, topic, lambda m: deliver(0, m), qos,
                                         raw=raw)]
    # A volatile publisher is incompatible with the transient-local subscription by design (the
    # volatile one takes it): no "incompatible QoS" warning for it.
    quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
    return [node.create_subscription(msg_type, topic, lambda m: deliver(0, m), qos,
                                     event_callbacks=quiet, raw=raw),
            node.create_subscription(msg_type, topic, lambda m: deliver(1, m),
                                     volatile_variant(qos), raw=raw)]
