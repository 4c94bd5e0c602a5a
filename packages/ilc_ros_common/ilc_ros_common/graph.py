"""How many subscriber nodes a publisher surely reaches, from the ROS graph.

``Publisher.get_subscription_count`` counts matched subscriptions, not nodes: the project's nodes
subscribe to the reference twice (transient local and volatile,
:mod:`ilc_ros_common.open_subscription`), and a transient-local publisher matches both. The
graph (``get_subscriptions_info_by_topic``) names each subscription's node but does not say which
are matched. :func:`matched_subscriber_nodes` therefore gives the fewest nodes the matched
subscriptions can belong to: a start gate that waits for k of them waits for k nodes.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo


def fewest_nodes(subscriptions_per_node: Iterable[int], matched: int) -> int:
    """The fewest nodes whose subscriptions (counts per node) hold ``matched`` of them: the
    number of the largest counts, largest first, that sum to at least ``matched``."""
    if matched <= 0:
        return 0
    counts = sorted(subscriptions_per_node, reverse=True)
    total = 0
    for k, count in enumerate(counts, start=1):
        total += count
        if total >= matched:
            return k
    return len(counts)  # more matched than the graph shows yet: the nodes it shows


def can_match(offered: QoSProfile, requested: QoSProfile) -> bool:
    """False if ``requested`` (a subscription's) asks more reliability or durability than
    ``offered`` (the publisher's) gives. Deadline and liveliness are not compared: the graph
    reports unset ones as infinite, and ``rclpy.qos.qos_check_compatible`` then refuses every
    pair."""
    if (requested.reliability == ReliabilityPolicy.RELIABLE
            and offered.reliability == ReliabilityPolicy.BEST_EFFORT):
        return False
    return not (requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and offered.durability == DurabilityPolicy.VOLATILE)


def matched_subscriber_nodes(publisher: Publisher,
                             subscriptions: Iterable[TopicEndpointInfo]) -> int:
    """Subscriber nodes ``publisher`` surely reaches: its matched subscriptions spread over as
    few of the nodes of ``subscriptions`` (the graph's, ``get_subscriptions_info_by_topic`` of
    its topic) with a subscription it can match (:func:`can_match`) as they can be."""
    per_node = Counter((info.node_namespace, info.node_name) for info in subscriptions
                       if can_match(publisher.qos_profile, info.qos_profile))
    return fewest_nodes(per_node.values(), publisher.get_subscription_count())
