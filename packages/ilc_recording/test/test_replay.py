"""Bag player: timing, rate, selection, remapping, loop, /clock, restored QoS, rosbags bags, CLI.

Real rclpy over DDS on ROS_DOMAIN_ID 72 (localhost discovery only); bags are real files written
by bag_io's writer or by the independent ``rosbags`` rosbag2 writer.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from ilc_recording.bag_io import BagError, BagWriter
from ilc_recording.bag_qos import INFINITE_NS, TopicQos
from ilc_recording.recorder import LATCHED
from ilc_recording.replay import BagPlayer, parse_remap
from ilc_ros_common.conversions import joint_state_msg, reference_to_msg
from ilc_ros_common.diagnostics import diagnostic_msg
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from robot_path.reference import JointReference
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

DOMAIN_ID = 72
JOINTS = ("a", "b")
TRAJ = "/joint_trajectory_controller/joint_trajectory"
JS = "/joint_states"
DIAG = "/diagnostics"
CLOCK = "/clock"
MS = 1_000_000
T0 = 5_000 * 1_000 * MS  # bag start, ns (like a system-time recording)
LATCHED_SUB = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
ALL_SUB = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def reference() -> JointTrajectory:
    t = np.linspace(0.0, 0.3, 4)
    q = np.column_stack([t, -t])
    return reference_to_msg(JointReference(JOINTS, t, q, effort=q * 2))


def js(k: int) -> JointState:
    q = np.array([float(k), -float(k)])
    return joint_state_msg(JOINTS, 0.04 * k, q, q, q)


def bag_messages() -> list[tuple[str, object, int]]:
    """Bag content: reference at 0, joint states every 40 ms from 20 ms, recorded /clock every
    80 ms from 40 ms (distinctive stamps, sec >= 1000), diagnostics at 310 ms; log times ns.
    Messages are >= 20 ms apart."""
    out: list[tuple[str, object, int]] = [(TRAJ, reference(), T0)]
    out += [(JS, js(k), T0 + (20 + 40 * k) * MS) for k in range(16)]
    out += [(CLOCK, Clock(clock=Time(sec=1000 + k)), T0 + (40 + 80 * k) * MS) for k in range(7)]
    out.append((DIAG, diagnostic_msg(0.3, "learner", "", "ok", "done", {"k": 1}), T0 + 310 * MS))
    return sorted(out, key=lambda m: m[2])


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "run_000.mcap"
    qos = {TRAJ: LATCHED, JS: TopicQos(history="keep_all", depth=0), DIAG: TopicQos(depth=100),
           CLOCK: TopicQos()}
    with BagWriter(path) as w:
        for topic, msg, t in bag_messages():
            w.write_message(topic, msg, t, qos[topic])
    return path


class Sink:
    """Subscriptions recording (topic, monotonic ns, message) in arrival order."""

    def __init__(self, ros, topics: dict[str, tuple[type, QoSProfile]],
                 name: str = "sink") -> None:
        self.node = ros.add(rclpy.create_node(name, context=ros.context))
        self.got: list[tuple[str, int, object]] = []
        self._lock = threading.Lock()
        for topic, (cls, qos) in topics.items():
            self.node.create_subscription(cls, topic, self._cb(topic), qos)

    def _cb(self, topic):
        def cb(msg) -> None:
            with self._lock:
                self.got.append((topic, time.monotonic_ns(), msg))
        return cb

    def of(self, topic: str) -> list:
        with self._lock:
            return [m for t, _, m in self.got if t == topic]


SINK_TOPICS = {TRAJ: (JointTrajectory, LATCHED_SUB), JS: (JointState, ALL_SUB),
               DIAG: (DiagnosticArray, ALL_SUB), CLOCK: (Clock, ALL_SUB)}


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_replay_keeps_order_and_timing_scaled_by_rate(ros, bag, rate):
    sink = Sink(ros, SINK_TOPICS)
    player = ros.add(BagPlayer(bag, rate=rate, context=ros.context))
    assert player.wait_for_subscribers(5.0)
    time.sleep(0.2)  # the sink's readers match the player's writers too
    player.play()
    assert player.wait(5.0) and player.error is None
    assert player.wait_for_acked(3.0) == []  # the reliable topics: all acknowledged
    sent = bag_messages()
    assert ros.wait_for(lambda: len(sink.got) == len(sent), 3.0), len(sink.got)
    assert [(t, m) for t, _, m in sink.got] == [(t, m) for t, m, _ in sent]
    arrival = np.array([a for _, a, _ in sink.got], float)
    expected = np.array([t for _, _, t in sent], float)
    err_ms = ((arrival - arrival[0]) - (expected - expected[0]) / rate) / 1e6
    assert np.abs(err_ms).max() < 30.0, err_ms.round(1)
    span = (arrival[-1] - arrival[0]) / ((expected[-1] - expected[0]) / rate)
    assert span == pytest.approx(1.0, abs=0.08)
    assert player.published == {TRAJ: 1, JS: 16, DIAG: 1, CLOCK: 7}


def test_topic_selection_and_remap(ros, bag):
    sink = Sink(ros, {"/replayed/joint_states": (JointState, ALL_SUB), **SINK_TOPICS})
    player = ros.add(BagPlayer(bag, rate=4.0, topics=["joint_states", TRAJ],
                               remap=parse_remap(["joint_states:=/replayed/joint_states"]),
                               context=ros.context))
    assert player.count_publishers(DIAG) == 0 and player.count_publishers(JS) == 0
    assert player.wait_for_subscribers(5.0)
    time.sleep(0.2)
    player.play()
    assert player.wait(5.0)
    assert ros.wait_for(lambda: len(sink.of("/replayed/joint_states")) == 16, 3.0)
    assert sink.of("/replayed/joint_states") == [js(k) for k in range(16)]
    assert sink.of(TRAJ) == [reference()]
    time.sleep(0.1)
    assert sink.of(JS) == [] and sink.of(DIAG) == [] and sink.of(CLOCK) == []
    assert set(player.published) == {JS, TRAJ}


def test_bad_arguments_raise_clear_errors(ros, bag):
    with pytest.raises(BagError, match=r"topics \['/nope'\] are not in"):
        BagPlayer(bag, topics=["/nope"], context=ros.context)
    with pytest.raises(BagError, match=r"remapped topics \['/typo'\]"):
        BagPlayer(bag, remap={"typo": "/x"}, context=ros.context)
    with pytest.raises(ValueError, match=r"rate 0\.0 must be positive"):
        BagPlayer(bag, rate=0.0, context=ros.context)
    with pytest.raises(ValueError, match="OLD:=NEW"):
        parse_remap(["joint_states=/x"])
    with pytest.raises(BagError, match="does not exist"):
        BagPlayer(bag.with_name("missing.mcap"), context=ros.context)


def test_transient_local_reference_reaches_a_late_subscriber(ros, bag):
    player = ros.add(BagPlayer(bag, rate=8.0, topics=[TRAJ, JS], context=ros.context))
    player.play()
    assert player.wait(5.0) and player.published[TRAJ] == 1
    late = Sink(ros, {TRAJ: (JointTrajectory, LATCHED_SUB), JS: (JointState, ALL_SUB)}, "late")
    assert ros.wait_for(lambda: len(late.of(TRAJ)) == 1, 3.0)
    assert late.of(TRAJ) == [reference()]
    time.sleep(0.2)
    assert late.of(JS) == []  # volatile topics are gone, as on the original system


def test_clock_published_instead_of_recorded_clock(ros, bag):
    sink = Sink(ros, {CLOCK: (Clock, ALL_SUB), JS: (JointState, ALL_SUB)})
    player = ros.add(BagPlayer(bag, rate=1.0, clock_hz=50.0, context=ros.context))
    assert CLOCK not in player.published
    assert player.wait_for_subscribers(5.0, [JS])
    assert ros.wait_for(lambda: player.count_subscribers(CLOCK) > 0)
    time.sleep(0.2)
    player.play()
    assert player.wait(5.0)
    assert ros.wait_for(lambda: len(sink.of(JS)) == 16, 3.0)
    stamps = np.array([c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in sink.of(CLOCK)])
    assert not any(1000 <= c.clock.sec < 1007 for c in sink.of(CLOCK))  # not the recorded one
    ticks = f"/clock ticks, ms after the bag start: {((stamps - T0) / MS).round(1).tolist()}"
    assert np.all(np.diff(stamps) > 0), ticks
    assert T0 <= stamps[0] < T0 + 25 * MS, ticks
    assert T0 + 600 * MS <= stamps[-1] <= T0 + 640 * MS, ticks  # they stop with the last message
    # 620 ms at 50 Hz: 32 ticks; a late tick is not made up for (no burst after a stall), so a
    # loaded machine may give fewer, but at the rate asked for
    assert 20 <= stamps.size <= 34, ticks
    assert 18 * MS <= np.median(np.diff(stamps)) <= 22 * MS, ticks


def test_loop_from_start_offset(ros, bag):
    sink = Sink(ros, {JS: (JointState, ALL_SUB), TRAJ: (JointTrajectory, LATCHED_SUB)})
    player = ros.add(BagPlayer(bag, rate=8.0, loop=True, start_offset=0.3, topics=[JS, TRAJ],
                               context=ros.context))
    assert player.wait_for_subscribers(5.0)
    time.sleep(0.2)
    player.play()
    tail = [js(k) for k in range(16) if 20 + 40 * k >= 300]
    assert ros.wait_for(lambda: len(sink.of(JS)) >= 2 * len(tail), 5.0)
    player.stop()
    assert player.done  # stop() joined the playback thread
    got = sink.of(JS)
    assert got[: 2 * len(tail)] == tail + tail
    assert sink.of(TRAJ) == []  # recorded before the offset


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3],
                         ids=["mcap", "sqlite3"])
def test_rosbags_written_bag_plays(ros, tmp_path, storage, rosbags_qos):
    store = get_typestore(Stores.ROS2_JAZZY)
    JointStateR = store.types["sensor_msgs/msg/JointState"]
    HeaderR = store.types["std_msgs/msg/Header"]
    TimeR = store.types["builtin_interfaces/msg/Time"]
    TrajR = store.types["trajectory_msgs/msg/JointTrajectory"]
    inf = INFINITE_NS  # as Jazzy writes it
    latched = rosbags_qos(TopicQos(depth=1, durability="transient_local", deadline_ns=inf,
                                   lifespan_ns=inf, liveliness="automatic",
                                   liveliness_lease_duration_ns=inf))
    bag_dir = tmp_path / "rosbags_bag"
    with RosbagsWriter(bag_dir, version=9, storage_plugin=storage) as w:
        c_js = w.add_connection(JS, "sensor_msgs/msg/JointState", typestore=store)
        c_tr = w.add_connection(TRAJ, "trajectory_msgs/msg/JointTrajectory", typestore=store,
                                offered_qos_profiles=[latched])
        header = HeaderR(stamp=TimeR(sec=0, nanosec=0), frame_id="")
        w.write(c_tr, T0, store.serialize_cdr(TrajR(header=header, joint_names=list(JOINTS),
                                                    points=[]), TrajR.__msgtype__))
        for k in range(5):
            v = np.array([k, 2.0 * k])
            msg = JointStateR(header=HeaderR(stamp=TimeR(sec=k, nanosec=0), frame_id=""),
                              name=list(JOINTS), position=v, velocity=v, effort=-v)
            w.write(c_js, T0 + (k + 1) * 30 * MS, store.serialize_cdr(msg, JointStateR.__msgtype__))
    sink = Sink(ros, {JS: (JointState, ALL_SUB)})
    player = ros.add(BagPlayer(bag_dir, rate=2.0, context=ros.context))
    assert player.wait_for_subscribers(5.0, [JS])
    time.sleep(0.2)
    player.play()
    assert player.wait(5.0) and player.error is None
    assert ros.wait_for(lambda: len(sink.of(JS)) == 5, 3.0)
    assert [list(m.effort) for m in sink.of(JS)] == [[-k, -2.0 * k] for k in range(5)]
    assert [m.header.stamp.sec for m in sink.of(JS)] == list(range(5))
    late = Sink(ros, {TRAJ: (JointTrajectory, LATCHED_SUB)}, "late")  # QoS restored
    assert ros.wait_for(lambda: len(late.of(TRAJ)) == 1, 3.0)
    assert list(late.of(TRAJ)[0].joint_names) == list(JOINTS)


#: A reliable keep-all joint-state subscriber in its own process; prints "ready".
SUBSCRIBER = """import sys, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("paused_sink")
node.create_subscription(JointState, sys.argv[1], lambda m: None, QoSProfile(
    history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
print("ready", flush=True)
rclpy.spin(node)
"""


def test_wait_for_acked_names_unacknowledged_topics_and_ends_when_stopped(ros, bag):
    # A subscriber stopped with SIGSTOP cannot acknowledge: the player names its topic, a stop
    # request ends the wait after one slice, and once it runs again everything is acknowledged.
    out = "/acked/joint_states"
    player = ros.add(BagPlayer(bag, rate=10.0, topics=[JS], remap={JS: out},
                               context=ros.context))
    sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, out], env=ros.env(),
                           stdout=subprocess.PIPE, text=True)
    try:
        assert sub.stdout.readline().strip() == "ready"
        assert player.wait_for_subscribers(10.0)
        time.sleep(0.5)  # its reader matches the player's writer too
        sub.send_signal(signal.SIGSTOP)
        player.play()
        assert player.wait(5.0) and player.error is None
        assert player.wait_for_acked(0.3) == [out]
        t0 = time.monotonic()
        assert player.wait_for_acked(60.0, stop=lambda: True) == [out]
        assert time.monotonic() - t0 < 10.0  # one slice of 0.1 s, not the 60 s
        sub.send_signal(signal.SIGCONT)
        assert player.wait_for_acked(15.0) == []
    finally:
        sub.send_signal(signal.SIGCONT)
        sub.kill()
        sub.wait()


CLI = "import sys; from ilc_recording.replay import main; sys.exit(main(sys.argv[1:]))"


def test_cli_plays_with_remap_and_reports_bad_topics(ros, bag):
    env = ros.env()
    sink = Sink(ros, {"/cli/joint_states": (JointState, ALL_SUB)})
    proc = subprocess.run(
        [sys.executable, "-c", CLI, str(bag), "--rate", "4", "--topics", "/joint_states",
         "--remap", "/joint_states:=/cli/joint_states", "--wait-for-subscribers", "1",
         "--delay", "0.2"], env=env, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    # It waited for the acknowledgements (--wait-for-all-acked, default 5 s) before exiting.
    assert "not every message was acknowledged" not in proc.stderr, proc.stderr
    assert ros.wait_for(lambda: len(sink.of("/cli/joint_states")) == 16, 3.0), (
        len(sink.of("/cli/joint_states")), proc.stderr)
    assert sink.of("/cli/joint_states") == [js(k) for k in range(16)]
    bad = subprocess.run([sys.executable, "-c", CLI, str(bag), "--topics", "/nope"], env=env,
                         capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "topics ['/nope'] are not in" in bad.stderr
    neg = subprocess.run([sys.executable, "-c", CLI, str(bag), "--wait-for-all-acked", "-1"],
                         env=env, capture_output=True, text=True, timeout=30)
    assert neg.returncode == 2 and neg.stderr == (
        "ilc-replay: --wait-for-all-acked -1 must be >= 0 s\n"), neg.stderr


#: main() called in a process of its own choosing: the DDS profile it sets is its own.
IN_PROCESS = """import os, sys
from ilc_recording.replay import main
before = dict(os.environ)
code = main(sys.argv[1:])
print(code, os.environ == before)
"""


def test_cli_called_in_process_leaves_the_environment_as_it_was(ros, bag):
    env = {k: v for k, v in ros.env().items()
           if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_BUILTIN_TRANSPORTS")}
    proc = subprocess.run([sys.executable, "-c", IN_PROCESS, str(bag), "--topics", "/nope"],
                          env=env, capture_output=True, text=True, timeout=30)
    assert proc.stdout.split() == ["2", "True"], (proc.stdout, proc.stderr)
    assert "topics ['/nope'] are not in" in proc.stderr


def test_older_two_topic_recording_plays_as_one_model_correction(ros, tmp_path):
    """A bag of the older form written by rosbags (alpha as Float64MultiArray on
    ilc/model_correction, the identification before it on ilc/identified_parameters) plays as
    ilc_interfaces/msg/ModelCorrection, the identification joined into its correction."""
    from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
    from ilc_ros_common.correction_msg import msg_to_model_correction

    store = get_typestore(Stores.ROS2_JAZZY)
    Array = store.types["std_msgs/msg/Float64MultiArray"]
    Layout = store.types["std_msgs/msg/MultiArrayLayout"]
    Dim = store.types["std_msgs/msg/MultiArrayDimension"]

    def array(dims: list[tuple[str, int]], offset: int, data: list[float]):
        return Array(layout=Layout(dim=[Dim(label=lb, size=n, stride=n) for lb, n in dims],
                                   data_offset=offset), data=np.array(data, float))

    s = [0.0, 0.5, 1.0]
    alpha0 = [v for k in range(3) for v in (s[k], 0.1 * k, -0.2 * k)]  # rows [s, a, b]
    alpha1 = [v for k in range(3) for v in (s[k], 1.0 + k, 2.0 + k)]
    labels = [f"tool0:{p}" for p in ("m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz",
                                     "iyz", "izz")]
    labels += [f"{kind}:{j}" for kind in ("coulomb", "viscous", "armature") for j in JOINTS]
    ident1 = np.arange(16.0) / 10
    corr, ident = "/ilc/model_correction", "/ilc/identified_parameters"
    bag_dir = tmp_path / "older_form"
    with RosbagsWriter(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_corr = w.add_connection(corr, Array.__msgtype__, typestore=store)
        c_ident = w.add_connection(ident, Array.__msgtype__, typestore=store)
        for conn, t, msg in [(c_corr, T0, array([("s", 3), ("s,a,b", 3)], 0, alpha0)),
                             (c_ident, T0 + 40 * MS, array([(",".join(labels), 16)], 1, ident1)),
                             (c_corr, T0 + 50 * MS, array([("s", 3), ("s,a,b", 3)], 1, alpha1))]:
            w.write(conn, t, store.serialize_cdr(msg, Array.__msgtype__))
    sink = Sink(ros, {corr: (ModelCorrectionMsg, ALL_SUB)})
    player = ros.add(BagPlayer(bag_dir, context=ros.context))
    assert player.topics == [corr]  # the identification is not played on its own topic
    assert player.wait_for_subscribers(5.0, [corr])
    time.sleep(0.2)
    player.play()
    assert player.wait(5.0) and player.error is None
    assert ros.wait_for(lambda: len(sink.of(corr)) == 2, 3.0)
    first, second = (msg_to_model_correction(m) for m in sink.of(corr))
    assert first.iteration == 0 and first.identified is None
    np.testing.assert_array_equal(first.alpha.alpha, [[0.0, 0.0], [0.1, -0.2], [0.2, -0.4]])
    assert second.iteration == 1 and second.joint_names == JOINTS
    np.testing.assert_array_equal(second.alpha.s, s)
    assert second.identified is not None and second.identified.payload_body == "tool0"
    np.testing.assert_array_equal(second.identified.vector(), ident1)
    assert sink.of(corr)[1].header.stamp.sec * 10**9 + sink.of(corr)[1].header.stamp.nanosec \
        == T0 + 50 * MS  # stamped with its log time


def test_cli_waits_for_subscriber_nodes_not_subscriptions_and_for_named_nodes(ros, bag):
    """One node with two subscriptions of the topic is one subscriber node: ``--wait-for-
    subscribers 2`` is not satisfied by it and says so; ``--wait-for-nodes`` with its name is,
    and a name no node has is reported."""
    node = ros.add(rclpy.create_node("twice", context=ros.context))
    got = []
    for _ in range(2):
        node.create_subscription(JointState, "/cli2/joint_states", got.append, ALL_SUB)
    base = [sys.executable, "-c", CLI, str(bag), "--topics", "/joint_states", "--remap",
            "/joint_states:=/cli2/joint_states", "--rate", "8", "--wait-for-all-acked", "0",
            "--wait-timeout", "15"]  # discovery on a loaded machine

    def replay(*extra: str) -> subprocess.CompletedProcess:
        return subprocess.run([*base, *extra], env=ros.env(), capture_output=True, text=True,
                              timeout=60)

    short = replay("--wait-for-subscribers", "2")
    assert short.returncode == 0, short.stderr
    assert "playing without /cli2/joint_states (1 of 2 subscriber nodes)" in short.stderr
    named = replay("--wait-for-nodes", "twice")
    assert named.returncode == 0 and "playing without" not in named.stderr, named.stderr
    assert ros.wait_for(lambda: len(got) >= 2 * 2 * 16, 5.0), len(got)  # both runs, both subs
    absent = replay("--wait-for-nodes", "twice,nobody")
    assert "playing without node nobody: not matched within 15 s" in absent.stderr
    bad = replay("--wait-for-subscribers", "0")
    assert bad.returncode == 2 and bad.stderr == (
        "ilc-replay: --wait-for-subscribers 0 must be >= 1 (subscriber nodes per topic)\n")
