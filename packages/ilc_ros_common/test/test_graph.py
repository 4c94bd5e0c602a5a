"""ilc_ros_common.graph: the subscriber nodes a publisher surely reaches (pure parts)."""

from __future__ import annotations

from ilc_ros_common.graph import can_match, fewest_nodes
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def test_matched_subscriptions_count_as_the_fewest_nodes_that_can_hold_them():
    assert fewest_nodes([2, 2, 2], 6) == 3  # every subscription of three nodes matched
    assert fewest_nodes([2, 2, 2], 5) == 3  # two nodes hold at most four of them
    assert fewest_nodes([2, 2, 2], 4) == 2  # could be two nodes' pairs: two for sure
    assert fewest_nodes([2, 1], 2) == 1  # one node's pair, or one each: one for sure
    assert fewest_nodes([1, 1, 1], 2) == 2
    assert fewest_nodes([2, 2], 0) == 0 and fewest_nodes([], 0) == 0


def test_more_matched_than_the_graph_shows_counts_the_nodes_it_shows():
    assert fewest_nodes([2], 3) == 1
    assert fewest_nodes([], 2) == 0


def test_a_subscription_asking_more_than_offered_cannot_match():
    offered = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    volatile_best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                                      durability=DurabilityPolicy.VOLATILE)
    assert can_match(offered, offered) and can_match(offered, volatile_best_effort)
    assert not can_match(volatile_best_effort, offered)
    assert not can_match(QoSProfile(depth=1, durability=DurabilityPolicy.VOLATILE), offered)
    assert can_match(QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                     volatile_best_effort)
