"""ilc_ros_common.wire over real DDS (domain 77): with the speed machinery on or off, a node
publishing and subscribing through the seam gets the same values; the fast and the rclpy paths
talk to each other; the Reporter logs and publishes, and with the profile on sends its figures."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common import speedups, wire
from ilc_ros_common.diagnostics import Reporter, diagnostic_level, diagnostic_values
from ilc_ros_common.speedups.profile import PROFILE, PROFILE_TOPIC, WALL_PUBLISH_KEY
from ilc_ros_common.topics import CLOCK_TOPIC, DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, JOINT_STATES_QOS
from rclpy.node import Node
from robot_path.reference import JointReference
from robot_path.stamps import from_ns, to_ns
from rosgraph_msgs.msg import Clock

DOMAIN_ID = 77
NAMES = ("j1", "j2", "j3")


def reference(k: int = 50) -> JointReference:
    rng = np.random.default_rng(3)
    t = from_ns(to_ns(np.arange(k) * 0.002))
    q, qd, qdd, tau = (rng.normal(size=(k, 3)) for _ in range(4))
    return JointReference(NAMES, t, q, qd, qdd, effort=tau)


def mode(fast: bool):
    """The speed machinery on (a context manager that switches it off again) or off."""
    from contextlib import nullcontext
    return speedups.enable_process() if fast else nullcontext()


@pytest.mark.parametrize("pub_fast,sub_fast", [(True, True), (False, False), (True, False),
                                               (False, True)])
def test_a_reference_arrives_the_same_on_either_path(ros, pub_fast, sub_fast):
    got = []
    with mode(sub_fast):
        sub = ros.add(Node("wire_ref_sub", context=ros.context))
        wire.subscribe_references(sub, got.append)
    pub_node = ros.add(Node("wire_ref_pub", context=ros.context))
    pub = wire.reference_publisher(pub_node)
    ros.wait_for(lambda: pub.get_subscription_count() >= 2, 10.0, "both reference subscriptions")
    ref = reference()
    with mode(pub_fast):
        wire.publish_reference(pub, ref, 12.345678901, "ilc_iteration=4")
    ros.wait_for(lambda: got, 10.0, "the reference")
    ros.wait_for(lambda: False, 0.3)  # the second subscription's copy is dropped meanwhile
    assert len(got) == 1
    assert got[0].frame_id == "ilc_iteration=4"
    back, stamp = got[0].decode()
    assert stamp == pytest.approx(12.345678901, abs=1e-9)
    assert back.joint_names == NAMES and np.array_equal(back.t, ref.t)
    for f in ("positions", "velocities", "accelerations", "effort"):
        assert np.array_equal(getattr(back, f), getattr(ref, f)), f


@pytest.mark.parametrize("fast", [True, False])
def test_joint_states_and_clock_keep_their_order_and_values(ros, fast):
    events: list = []
    others: list = []
    sub = ros.add(Node("wire_js_sub", context=ros.context))
    wire.subscribe_joint_states(sub, NAMES, lambda t, p, v, e: events.append(
        ("js", t, list(p), list(v), list(e))), JOINT_STATES_QOS, others.append)
    sub.create_subscription(Clock, CLOCK_TOPIC, lambda m: events.append(
        ("clock", m.clock.sec + m.clock.nanosec * 1e-9)), 10)
    with mode(fast):
        node = ros.add(Node("wire_js_pub", context=ros.context))
        stream = wire.StateStream(node, NAMES, JOINT_STATES_QOS)
    ros.wait_for(lambda: stream.subscription_count >= 1, 10.0, "the joint-state reader")
    ros.wait_for(lambda: False, 0.3)  # the clock reader too
    rng = np.random.default_rng(5)
    q, qd, tau = (rng.normal(size=(4, 3)) for _ in range(3))
    stamps = np.array([1_000_000_001, 1_002_000_001, 1_004_000_001, 1_006_000_001], np.int64)
    with mode(fast):
        stream.samples(stamps, q, qd, tau, clocks=[(0, 1.000000001), (2, 1.004000001),
                                                   (4, 1.006000001)])
        assert stream.drain() is None
        stream.samples(np.array([2_500_000_000]), q[:1], qd[:1], tau[:1], clocks=[(1, 2.5)])
    ros.wait_for(lambda: len(events) >= 9, 10.0, "the messages")
    stream.close()
    kinds = [e[0] for e in events]
    js = [e for e in events if e[0] == "js"]
    assert [e[1] for e in js] == pytest.approx([1.000000001, 1.002000001, 1.004000001,
                                                1.006000001, 2.5], abs=1e-12)
    for i in range(4):
        assert js[i][2:] == (list(q[i]), list(qd[i]), list(tau[i]))
    clocks = [e[1] for e in events if e[0] == "clock"]
    assert clocks == pytest.approx([1.000000001, 1.004000001, 1.006000001, 2.5], abs=1e-12)
    assert kinds.count("js") == 5 and not others


def test_joint_states_of_other_joints_go_to_on_other(ros):
    samples, others = [], []
    with mode(True):
        sub = ros.add(Node("wire_other_sub", context=ros.context))
        wire.subscribe_joint_states(sub, NAMES, lambda *a: samples.append(a), JOINT_STATES_QOS,
                                    others.append)
    node = ros.add(Node("wire_other_pub", context=ros.context))
    stream = wire.StateStream(node, ("a", "b"), JOINT_STATES_QOS)
    ros.wait_for(lambda: stream.subscription_count >= 1, 10.0, "the reader")
    stream.samples(np.array([1_000_000_000]), np.zeros((1, 2)), np.zeros((1, 2)),
                   np.zeros((1, 2)))
    ros.wait_for(lambda: others, 10.0, "the foreign joint state")
    assert others == [["a", "b"]] and not samples


@pytest.mark.parametrize("fast", [True, False])
def test_joint_states_in_another_order_go_to_on_named_with_their_values(ros, fast):
    samples, others, named = [], [], []
    with mode(fast):
        sub = ros.add(Node(f"wire_named_sub_{int(fast)}", context=ros.context))
        wire.subscribe_joint_states(sub, NAMES, lambda *a: samples.append(a), JOINT_STATES_QOS,
                                    others.append,
                                    on_named=lambda *a: named.append((a[0], a[1],
                                                                      *map(list, a[2:]))))
    node = ros.add(Node(f"wire_named_pub_{int(fast)}", context=ros.context))
    order = ("j3", "finger", "j1", "j2")
    stream = wire.StateStream(node, order, JOINT_STATES_QOS)
    ros.wait_for(lambda: stream.subscription_count >= 1, 10.0, "the reader")
    q, qd, tau = np.arange(4.0), np.arange(4.0) + 10, np.arange(4.0) + 20
    stream.samples(np.array([1_500_000_000]), q[None], qd[None], tau[None])
    ros.wait_for(lambda: named, 10.0, "the driver's joint state")
    assert named == [(list(order), 1.5, list(q), list(qd), list(tau))]
    assert not samples and not others


def test_reporter_logs_publishes_and_sends_the_profile_with_ok_reports(ros):
    statuses, figures = [], []
    probe = ros.add(Node("wire_diag_probe", context=ros.context))
    probe.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC,
                              lambda m: statuses.extend(m.status), DIAGNOSTICS_QOS)
    probe.create_subscription(DiagnosticArray, PROFILE_TOPIC, lambda m: figures.extend(m.status),
                              10)
    PROFILE.enabled = True
    try:
        node = ros.add(Node("wire_reporter", context=ros.context))
        rep = Reporter(node, "test: status", "robot")
        ros.wait_for(lambda: node.count_subscribers(PROFILE_TOPIC) >= 1, 10.0, "the probe")
        PROFILE.add(WALL_PUBLISH_KEY, 0.25)
        rep.report("warn", "a warning", {"iteration": 1}, 1.5)  # clears, sends no profile
        PROFILE.add(WALL_PUBLISH_KEY, 0.5)
        rep.report("ok", "done", {"iteration": 2, "x": 0.125}, 2.0)
    finally:
        PROFILE.enabled = False
        PROFILE.take()
    ros.wait_for(lambda: len(statuses) >= 2 and figures, 10.0, "the reports")
    warn, ok = statuses
    assert diagnostic_level(warn) == 1 and warn.message == "a warning"
    assert diagnostic_level(ok) == 0 and diagnostic_values(ok) == {"iteration": "2", "x": "0.125"}
    assert len(figures) == 1 and figures[0].name == "test: status"
    assert diagnostic_values(figures[0]) == {"iteration": "2", WALL_PUBLISH_KEY: "0.5"}
