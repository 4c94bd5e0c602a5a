"""The planner's start gate counts subscriber nodes: ``planner.wait_for_subscribers`` (domain 69).

The simulator, the learner and the recorder each subscribe to the reference twice (transient
local and volatile, ``ilc_ros_common.open_subscription``), and the planner's transient-local
publisher matches both subscriptions of a node: one node must not open a gate of two.
"""

from __future__ import annotations

import time

from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.testing import RosHarness
from ilc_ros_common.topics import TRAJECTORY_QOS, TRAJECTORY_TOPIC
from rclpy.node import Node
from rclpy.parameter import Parameter
from topt_planner.planner_node import PlannerNode
from trajectory_msgs.msg import JointTrajectory

DOMAIN_ID = 69


def _subscriber(h: RosHarness, name: str, got: list) -> Node:
    node = h.add(Node(name, context=h.context))
    create_open_subscription(node, JointTrajectory, TRAJECTORY_TOPIC, got.append, TRAJECTORY_QOS)
    return node


def test_the_gate_of_two_waits_for_a_second_node_not_a_second_subscription(make_ros,
                                                                           planar2_file):
    h = make_ros(DOMAIN_ID, planar2_file)
    # no recovery wait: once the gate opens the reference goes out within a start-timer tick
    gate = [Parameter("planner.grid_intervals", Parameter.Type.INTEGER, 100),
            Parameter("learner.mode", Parameter.Type.STRING, "alpha"),
            Parameter("planner.recovery_wait", Parameter.Type.DOUBLE, 0.0),
            Parameter("planner.wait_for_subscribers", Parameter.Type.INTEGER, 2)]
    first: list = []
    _subscriber(h, "first_subscriber", first)
    planner = h.add(PlannerNode(context=h.context, parameter_overrides=gate))
    h.wait_for(lambda: planner.pub_traj.get_subscription_count() >= 2, 10.0,
               "both subscriptions of the first node matched")
    assert planner.missing_subscribers() == ["1 more"]
    time.sleep(1.0)  # 20 ticks of the planner's start timer: the gate stays shut
    assert first == [] and not planner.protocol.started

    second: list = []
    _subscriber(h, "second_subscriber", second)
    h.wait_for(lambda: first and second, 10.0, "the iteration-0 reference at both nodes")
    assert planner.missing_subscribers() == [] and planner.protocol.started
    assert len(first) == len(second) == 1  # each node gets it once, from either subscription
