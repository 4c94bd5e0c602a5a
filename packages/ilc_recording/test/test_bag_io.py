"""MCAP writing/reading (bag_io, bag_qos, msg_definitions) and the run recorder.

Files written here are checked with independent readers: ``rosbags`` (types rebuilt from the
bag's own ros2msg schemas, QoS parsed from offered_qos_profiles) and ``mcap_ros2``'s decoder.
Recorder tests run real rclpy over DDS on ROS_DOMAIN_ID 71, localhost discovery only.
"""

from __future__ import annotations

import itertools
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from ilc_recording.bag_io import (
    BagError,
    BagReader,
    BagWriter,
    partial_path,
    read_messages,
    run_metadata,
)
from ilc_recording.bag_qos import (
    INFINITE_NS,
    QosFormatError,
    TopicQos,
    dump_offered_qos,
    parse_offered_qos,
    playback_qos,
)
from ilc_recording.msg_definitions import (
    MessageTypeError,
    full_definition,
    msg_dependencies,
    msg_text,
    type_hash,
)
from ilc_recording.recorder import (
    DEFAULT_TOPICS,
    LATCHED,
    RunRecorder,
    cdr_stamp_ns,
    diagnostics_iteration,
)
from ilc_ros_common.conversions import (
    joint_state_msg,
    msg_to_reference,
    reference_to_msg,
    seconds_to_time,
)
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.diagnostics import diagnostic_msg
from ilc_ros_common.diagnostics_contract import LEARNER_STATUS, PLANNER_STATUS, SIM_STATUS
from ilc_ros_common.speedups.shm_segments import mapped_segments, remove_dead_segments
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, HistoryPolicy
from rclpy.serialization import serialize_message
from robot_path.model_correction import ModelCorrection
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference
from rosbags.interfaces import QosDurability, QosTime
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

DOMAIN_ID = 71
JOINTS = ("shoulder", "elbow")
TRAJ = "/joint_trajectory_controller/joint_trajectory"
JS = "/joint_states"
CORR = "/ilc/model_correction"
DIAG = "/diagnostics"
CLOCK = "/clock"
TYPES = {TRAJ: "trajectory_msgs/msg/JointTrajectory", JS: "sensor_msgs/msg/JointState",
         CORR: "ilc_interfaces/msg/ModelCorrection", DIAG: "diagnostic_msgs/msg/DiagnosticArray",
         CLOCK: "rosgraph_msgs/msg/Clock"}
SPEC_QOS = {"/" + s.name.lstrip("/"): s.qos for s in DEFAULT_TOPICS}
JAZZY_QOS_YAML = """- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""
V8_QOS_YAML = JAZZY_QOS_YAML.replace("keep_last", "1").replace("reliable", "1").replace(
    "transient_local", "1").replace("automatic", "1")


def reference(k: int = 5, offset: float = 0.0) -> JointTrajectory:
    t = np.linspace(0.0, 0.4, k)
    q = np.column_stack([np.sin(t) + offset, np.cos(t)])
    return reference_to_msg(JointReference(JOINTS, t, q, np.gradient(q, axis=0),
                                           np.zeros_like(q), effort=2.0 * q))


def correction(iteration: int):
    s = np.linspace(0.0, 1.0, 4)
    return model_correction_to_msg(ModelCorrection(PathCorrection(
        s, np.column_stack([s, -s]) * (iteration + 1), JOINTS, iteration)))


def sample_messages(t0: int = 1_000_000_000) -> list[tuple[str, object, int]]:
    """One run's worth of messages of every recorded type with log times (ns)."""
    out: list[tuple[str, object, int]] = [(TRAJ, reference(), t0)]
    for i in range(6):
        q = np.array([0.1 * i, -0.2 * i])
        out.append((JS, joint_state_msg(JOINTS, 0.001 * i, q, q / 2, q * 3),
                    t0 + 10_000_000 * (i + 1)))
        out.append((CLOCK, Clock(clock=joint_state_msg(JOINTS, 0.001 * i, q, q, q).header.stamp),
                    t0 + 10_000_000 * (i + 1) + 1))
    out.append((DIAG, diagnostic_msg(0.5, "learner", "sim", "warn", "iteration done",
                                     {"duration": 0.4, "rms": float("nan")}), t0 + 80_000_000))
    out.append((CORR, correction(0), t0 + 90_000_000))
    return out


def write_sample_bag(path: Path) -> list[tuple[str, object, int]]:
    msgs = sample_messages()
    with BagWriter(path, metadata=run_metadata("unit", 0, "v0.1-3-gabc")) as w:
        for topic, type_name in TYPES.items():
            w.add_topic(topic, type_name, SPEC_QOS[topic])
        for topic, msg, t in msgs:
            w.write_message(topic, msg, t)
    return msgs


# --------------------------------------------------------------------------- definitions, QoS


def test_full_definition_lists_every_dependency_once_and_hash_matches_rosbags():
    text = full_definition("trajectory_msgs/msg/JointTrajectory")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                       "MSG: trajectory_msgs/JointTrajectoryPoint",
                       "MSG: builtin_interfaces/Duration"]
    assert text.count("=" * 80 + "\nMSG: ") == 4
    store = get_typestore(Stores.EMPTY)
    for type_name in TYPES.values():
        store.register(get_types_from_msg(full_definition(type_name), type_name))
        assert type_hash(type_name) == store.hash_rihs01(type_name), type_name
    assert msg_dependencies("# c\nuint8 OK=0\nKeyValue[] values  # x\nstring<=5 s\n",
                            "diagnostic_msgs") == ["diagnostic_msgs/KeyValue"]
    with pytest.raises(MessageTypeError, match="no_such_pkg"):
        full_definition("no_such_pkg/msg/Thing")
    with pytest.raises(MessageTypeError, match="not of the form"):
        full_definition("JointState")


def test_offered_qos_reads_jazzy_and_v8_forms_and_round_trips():
    jazzy = parse_offered_qos(JAZZY_QOS_YAML)
    assert jazzy == parse_offered_qos(V8_QOS_YAML)
    (q,) = jazzy
    assert (q.history, q.depth, q.reliability, q.durability, q.liveliness) == (
        "keep_last", 1, "reliable", "transient_local", "automatic")
    assert q.deadline_ns == INFINITE_NS
    assert parse_offered_qos(dump_offered_qos(jazzy)) == jazzy
    assert dump_offered_qos([q]) == JAZZY_QOS_YAML
    # Memoized per tuple of profiles (every run file dumps the same ones again), by value.
    volatile = TopicQos(depth=1000)
    two = dump_offered_qos([q, volatile])
    assert dump_offered_qos((q, volatile)) is two
    assert parse_offered_qos(two) == [q, volatile]
    assert dump_offered_qos([volatile, q]) != two and dump_offered_qos([]) == ""
    profile = q.to_profile()
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 1
    graph = TopicQos(history="unknown", depth=0, durability="transient_local")
    assert graph.to_profile().history == HistoryPolicy.KEEP_LAST
    assert graph.to_profile().depth == 10
    assert playback_qos([]) == TopicQos()
    assert playback_qos([q, TopicQos()]) == TopicQos()  # disagreeing offers -> default
    assert parse_offered_qos("") == []
    with pytest.raises(QosFormatError, match="entry 0 lacks 'depth'"):
        parse_offered_qos("- {history: keep_last}")
    with pytest.raises(QosFormatError, match="not a list"):
        parse_offered_qos("history: keep_last")
    with pytest.raises(QosFormatError, match="durability 'sticky'"):
        TopicQos(durability="sticky")


# --------------------------------------------------------------------------- writer + readers


def test_written_bag_opens_with_rosbags_mcap_ros2_and_bag_reader(tmp_path, rosbags_qos):
    path = tmp_path / "run_000.mcap"
    sent = write_sample_bag(path)
    assert path.exists() and not partial_path(path).exists()

    with open(path, "rb") as f:  # format as the ros2 profile and rosbag2 need it
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(sent)
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        chans = {c.topic: c for c in summary.channels.values()}
        assert chans[JS].metadata["topic_type_hash"] == type_hash(TYPES[JS])
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert records["ilc_run"] == {"scenario": "unit", "iteration": "0",
                                      "revision": "v0.1-3-gabc"}

    store = get_typestore(Stores.EMPTY)  # rosbags, types only from the bag's schemas
    with RosbagsReader(path) as rb:
        conns = {c.topic: c for c in rb.connections}
        assert {t: c.msgtype for t, c in conns.items()} == TYPES
        for topic, conn in conns.items():
            assert conn.ext.offered_qos_profiles == [rosbags_qos(SPEC_QOS[topic])], topic
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        decoded = [(c.topic, t, store.deserialize_cdr(raw, c.msgtype))
                   for c, t, raw in rb.messages()]
    assert [(t, ts) for t, ts, _ in decoded] == [(t, ts) for t, _, ts in sent]
    for (_, _, got), (topic, msg, _) in zip(decoded, sent):
        if topic == TRAJ:
            assert [list(p.positions) for p in got.points] == [list(p.positions)
                                                               for p in msg.points]
            assert got.points[-1].time_from_start.nanosec == msg.points[-1].time_from_start.nanosec
        elif topic == JS:
            assert list(got.name) == list(msg.name)
            assert got.effort.tolist() == list(msg.effort)
        elif topic == CORR:
            assert got.iteration == 0 and got.alpha.tolist() == list(msg.alpha)
            assert list(got.joint_names) == list(JOINTS) and not got.identified
        elif topic == DIAG:
            assert got.status[0].values[1].value == "nan" and got.status[0].level == 1

    with open(path, "rb") as f:  # mcap_ros2 decodes from the same schemas
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        dec = [(ch.topic, m) for _, ch, _, m in reader.iter_decoded_messages()]
    assert [t for t, _ in dec] == [t for t, _, _ in sent]
    assert list(dec[0][1].joint_names) == list(JOINTS)
    assert list(dec[-1][1].joint_names) == list(JOINTS) and dec[-1][1].iteration == 0

    with BagReader(path) as br:
        assert br.topics[TRAJ].qos == (LATCHED,)
        assert br.topics[JS].message_count == 6
        assert (br.start_time_ns, br.end_time_ns) == (sent[0][2], sent[-1][2])
        assert br.metadata_record()["revision"] == "v0.1-3-gabc"
        got = list(br.messages())
    assert [(m.topic, m.message, m.log_time_ns) for m in got] == sent
    ref = msg_to_reference(got[0].message)
    assert ref.joint_names == JOINTS and ref.effort.shape == (5, 2)
    assert msg_to_model_correction(got[-1].message).iteration == 0
    assert [m.topic for m in read_messages(path, [CORR])] == [CORR]


def test_writer_is_atomic_and_rejects_bad_use(tmp_path):
    path = tmp_path / "r.mcap"
    w = BagWriter(path)
    w.add_topic(JS, "sensor_msgs/JointState")
    w.write_message(JS, JointState(name=["a"], position=[1.0]), 5)
    assert partial_path(path).exists() and not path.exists()
    unfinished = tmp_path / "unfinished.mcap"  # what SIGKILL leaves, under a .mcap name
    unfinished.write_bytes(partial_path(path).read_bytes())
    with pytest.raises(BagError, match="not a complete MCAP"):
        BagReader(unfinished)
    with pytest.raises(BagError, match="'/nope' was not added"):
        w.write("/nope", b"", 1)
    with pytest.raises(BagError, match="is 'sensor_msgs/msg/JointState'"):
        w.add_topic(JS, "std_msgs/msg/Float64MultiArray")
    assert w.finish() == path and path.exists() and not partial_path(path).exists()
    with pytest.raises(BagError, match="finished"):
        w.write_message(JS, JointState(), 6)
    with pytest.raises(BagError, match="exists already"):
        BagWriter(path)
    with BagReader(path) as br, pytest.raises(BagError, match=r"topics \['/x'\] are not"):
        list(br.raw_messages(["/x"]))


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3],
                         ids=["mcap", "sqlite3"])
def test_rosbags_written_directory_reads(tmp_path, storage, rosbags_qos):
    store = get_typestore(Stores.ROS2_JAZZY)
    # the project's own message, registered from its installed definition
    store.register(get_types_from_msg(msg_text(TYPES[CORR]), TYPES[CORR]))
    bag = tmp_path / "bag"
    sent = sample_messages()
    with RosbagsWriter(bag, version=9, storage_plugin=storage) as w:
        conns = {t: w.add_connection(t, TYPES[t], typestore=store,
                                     offered_qos_profiles=[rosbags_qos(SPEC_QOS[t])])
                 for t in TYPES}
        w.set_custom_data("scenario", "unit")
        from rclpy.serialization import serialize_message
        for topic, msg, t in sent:
            w.write(conns[topic], t, serialize_message(msg))
    with BagReader(bag) as br:
        assert {t: i.type_name for t, i in br.topics.items()} == TYPES
        assert br.topics[TRAJ].qos == (LATCHED,)
        assert br.metadata_record("custom_data") == {"scenario": "unit"}
        assert (br.start_time_ns, br.end_time_ns) == (sent[0][2], sent[-1][2])
        got = [(m.topic, m.message, m.log_time_ns) for m in br.messages()]
    assert got == sent


# --------------------------------------------------------------------------- recorder (DDS)


def publishers(node):
    return {t: node.create_publisher(type(m), t, SPEC_QOS[t].to_profile())
            for t, m, _ in sample_messages()}


def publish_run(pubs, iteration: int, n_js: int = 5) -> None:
    pubs[TRAJ].publish(reference(offset=iteration))
    for i in range(n_js):
        q = np.array([iteration, i], float)
        pubs[JS].publish(joint_state_msg(JOINTS, 0.001 * i, q, q, q))
    pubs[DIAG].publish(diagnostic_msg(0.0, "learner", "", "ok", f"run {iteration}", {}))
    time.sleep(0.2)  # let the other topics arrive before the run-ending correction
    pubs[CORR].publish(correction(iteration))


def test_recorder_writes_one_file_per_run_and_keeps_messages_between_runs(ros, tmp_path):
    finished = []
    rec = ros.add(RunRecorder(tmp_path, scenario="unit", revision="rev1", context=ros.context,
                              grace=0.3,
                              on_run_finished=lambda p, m: finished.append((p.name, m))))
    src = ros.add(rclpy.create_node("source", context=ros.context))
    pubs = publishers(src)
    assert ros.wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()))
    time.sleep(0.3)  # let the recorder's readers match our writers as well
    publish_run(pubs, 0)
    assert ros.wait_for(lambda: len(finished) == 1)
    q = np.array([9.0, 9.0])
    pubs[JS].publish(joint_state_msg(JOINTS, 0.5, q, q, q))  # between runs
    time.sleep(0.2)
    publish_run(pubs, 1)
    assert ros.wait_for(lambda: len(finished) == 2)
    pubs[JS].publish(joint_state_msg(JOINTS, 0.9, q, q, q))  # pending at stop
    time.sleep(0.2)
    rec.stop()

    assert [name for name, _ in finished] == ["run_000.mcap", "run_001.mcap"]
    assert finished[1][1] | {} == {"scenario": "unit", "iteration": "1", "revision": "rev1",
                                   "end_reason": "correction", "complete": "true",
                                   "message_count": "9"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pending_002.mcap", "run_000.mcap",
                                                          "run_001.mcap"]
    # DDS keeps order per topic, not across topics: compare per topic; the correction is last
    run0 = list(read_messages(tmp_path / "run_000.mcap"))
    assert sorted(m.topic for m in run0) == sorted([TRAJ, *[JS] * 5, DIAG, CORR])
    assert [m.message.position[1] for m in run0 if m.topic == JS] == [0, 1, 2, 3, 4]
    assert run0[-1].topic == CORR and msg_to_model_correction(run0[-1].message).iteration == 0
    run1 = list(read_messages(tmp_path / "run_001.mcap"))
    assert sorted(m.topic for m in run1) == sorted([TRAJ, *[JS] * 6, DIAG, CORR])
    # the message received between the runs opens run 1's file
    assert list(run1[0].message.position) == [9.0, 9.0] and run1[-1].topic == CORR
    assert [m.topic for m in read_messages(tmp_path / "pending_002.mcap")] == [JS]

    with BagReader(tmp_path / "run_001.mcap") as br:
        # offered QoS from the graph: durability of the latched reference, history from spec
        assert br.topics[TRAJ].qos[0].durability == "transient_local"
        assert br.topics[TRAJ].qos[0].depth == 1
        live = rec.get_publishers_info_by_topic(JS)[0].topic_type_hash
        assert br.topics[JS].type_hash == str(live)  # hash equals what rclpy's typesupport says
        assert br.topics[CLOCK].message_count == 0  # topic present, nothing published
    with RosbagsReader(tmp_path / "run_001.mcap") as rb:  # rosbags parses the graph's offers
        (offer,) = next(c for c in rb.connections if c.topic == TRAJ).ext.offered_qos_profiles
    assert (offer.durability, offer.depth) == (QosDurability.TRANSIENT_LOCAL, 1)
    assert offer.deadline == QosTime(9223372036, 854775807)  # infinite, as Jazzy writes it


# --------------------------------------------------------------------------- run boundaries
# The recorder's routing rules, fed in a fixed order with RunRecorder.record (what its
# subscriptions call), so each race is reproduced exactly; the files are real MCAP files.


LOG_TIMES = itertools.count(1_000_000_000, 1_000_000)


def feed(rec: RunRecorder, sequence: list[tuple[str, object]]) -> None:
    """Record ``(topic, message)`` pairs in this order, log times 1 ms apart."""
    for topic, msg in sequence:
        rec.record(topic, serialize_message(msg), next(LOG_TIMES))


def stamped_reference(offset: float, start_s: float) -> JointTrajectory:
    msg = reference(offset=offset)
    msg.header.stamp = seconds_to_time(start_s)
    return msg


def js_at(stamp_s: float, tag: float) -> JointState:
    q = np.array([tag, stamp_s])
    return joint_state_msg(JOINTS, stamp_s, q, q, q)


def report(name: str, **values) -> DiagnosticArray:
    return diagnostic_msg(0.0, name, "planar2", "ok", "done", values)


def contents(path: Path) -> list[tuple[str, object]]:
    return [(m.topic, m.message) for m in read_messages(path)]


def test_reference_overtaking_its_correction_keeps_the_run_open_for_it(ros, tmp_path):
    """Learner publishes diagnostics + correction 0, the planner at once reference 1: the
    recorder gets reference 1 (and the planner's report) first."""
    finished = []
    rec = ros.add(RunRecorder(tmp_path, scenario="race", revision="r1", context=ros.context,
                              metadata={"scenario_params": '{"a": 1}', "oracle_duration_s": 1.5},
                              on_run_finished=lambda p, m: finished.append((p.name, m))))
    ref0, ref1 = stamped_reference(0.0, 100.0), stamped_reference(1.0, 101.0)
    idle0 = js_at(99.9, 9.0)
    run0 = [js_at(100.0 + 0.001 * i, 0.0) for i in range(5)]
    clock0 = Clock(clock=seconds_to_time(100.004))
    post0, post_clock0 = js_at(100.6, 0.0), Clock(clock=seconds_to_time(100.6))
    plan1 = report(PLANNER_STATUS, iteration=1, duration_s=0.4)
    early1, first1, later1 = js_at(100.995, 1.0), js_at(101.0, 1.0), js_at(101.002, 1.0)
    tail1 = js_at(101.6, 1.0)
    sim = report(SIM_STATUS, run=0)  # no 'iteration': routed by arrival
    learned0, learned1 = (report(LEARNER_STATUS, iteration=i) for i in (0, 1))
    late = report(LEARNER_STATUS, iteration=0)
    feed(rec, [(JS, idle0), (TRAJ, ref0), *[(JS, m) for m in run0], (CLOCK, clock0),
               (DIAG, plan1), (TRAJ, ref1)])
    assert rec.open_iterations == [0, 1]
    feed(rec, [(JS, post0), (CLOCK, post_clock0), (JS, early1), (JS, first1), (DIAG, sim),
               (DIAG, learned0), (CORR, correction(0))])
    assert rec.open_iterations == [1]
    feed(rec, [(JS, later1), (DIAG, learned1), (CORR, correction(1)), (DIAG, late)])
    assert rec.open_iterations == [1]  # corrected; open for joint states still on the way
    feed(rec, [(JS, tail1)])  # e.g. the learner's post-roll, received after the correction
    rec.stop()

    assert [name for name, _ in finished] == ["run_000.mcap", "run_001.mcap"]
    for it, (_, meta) in enumerate(finished):
        assert meta["end_reason"] == "correction" and meta["complete"] == "true"
        assert meta["iteration"] == str(it)
        assert (meta["scenario_params"], meta["oracle_duration_s"]) == ('{"a": 1}', "1.5")
    assert contents(tmp_path / "run_000.mcap") == [
        (JS, idle0), (TRAJ, ref0), *[(JS, m) for m in run0], (CLOCK, clock0), (JS, post0),
        (CLOCK, post_clock0), (DIAG, learned0), (CORR, correction(0))]
    assert contents(tmp_path / "run_001.mcap") == [
        (DIAG, plan1), (TRAJ, ref1), (JS, early1), (JS, first1), (DIAG, sim), (JS, later1),
        (DIAG, learned1), (CORR, correction(1)), (JS, tail1)]
    assert contents(tmp_path / "pending_002.mcap") == [(DIAG, late)]


def test_overtaken_run_ends_after_the_grace_or_at_a_later_correction(ros, tmp_path):
    finished = []
    rec = ros.add(RunRecorder(tmp_path, context=ros.context, grace=0.3,
                              on_run_finished=lambda p, m: finished.append((p.name, m))))
    ref0, ref1, ref3 = (stamped_reference(float(i), 10.0 * (i + 1)) for i in (0, 1, 3))
    ref2 = reference(offset=2.0)  # stamp 0: start unknown, takes joint states by arrival
    before_all, in1, in2 = js_at(5.0, 0.0), js_at(20.5, 1.0), js_at(25.0, 2.0)
    feed(rec, [(TRAJ, ref0), (TRAJ, ref1), (JS, before_all), (JS, in1)])
    assert rec.open_iterations == [0, 1]
    # run 0 gets no correction: the steady-clock timer ends it once the grace expired
    assert ros.wait_for(lambda: rec.open_iterations == [1], 3.0)
    assert finished == [("run_000.mcap", finished[0][1])]
    assert (finished[0][1]["end_reason"], finished[0][1]["complete"]) == ("superseded",
                                                                         "false")
    feed(rec, [(CORR, correction(0)),  # too late for run 0: stays in the newest run
               (TRAJ, ref2), (JS, in2), (TRAJ, ref3)])
    assert rec.open_iterations == [1, 2, 3]
    feed(rec, [(CORR, correction(3))])  # corrections come in order: 1 and 2 will not come
    assert rec.open_iterations == [3]
    # no joint state of a later run shows that run 3's are all in: it ends after the grace
    assert ros.wait_for(lambda: rec.open_iterations == [], 3.0)
    assert [(n, m["end_reason"]) for n, m in finished] == [
        ("run_000.mcap", "superseded"), ("run_001.mcap", "superseded"),
        ("run_002.mcap", "superseded"), ("run_003.mcap", "correction")]
    assert contents(tmp_path / "run_000.mcap") == [(TRAJ, ref0), (JS, before_all)]
    assert contents(tmp_path / "run_001.mcap") == [(TRAJ, ref1), (JS, in1),
                                                   (CORR, correction(0))]
    assert contents(tmp_path / "run_002.mcap") == [(TRAJ, ref2), (JS, in2)]
    assert contents(tmp_path / "run_003.mcap") == [(TRAJ, ref3), (CORR, correction(3))]
    with pytest.raises(ValueError, match=r"grace -1\.0 s"):
        RunRecorder(tmp_path, context=ros.context, grace=-1.0, node_name="bad")


def test_a_lagging_tail_keeps_its_run_open_past_the_grace(ros, tmp_path):
    """The recorder drains the 1 kHz stream behind the learner: a corrected run's own samples
    still arriving one grace period after its correction keep its file open for them."""
    rec = ros.add(RunRecorder(tmp_path, context=ros.context, grace=0.3))
    ref0, ref1 = stamped_reference(0.0, 10.0), stamped_reference(1.0, 20.0)
    head = [js_at(10.0 + 0.001 * i, 0.0) for i in range(3)]
    tail = [js_at(10.5 + 0.001 * i, 0.0) for i in range(4)]
    feed(rec, [(TRAJ, ref0), *[(JS, m) for m in head], (CORR, correction(0))])
    for m in tail:  # 0.8 s in all, > grace, but never 0.3 s without a sample of run 0
        time.sleep(0.2)
        feed(rec, [(JS, m)])
    assert rec.open_iterations == [0]
    first1 = js_at(20.0, 1.0)
    feed(rec, [(TRAJ, ref1), (JS, first1)])  # a newer run's sample: run 0's are all in
    assert rec.open_iterations == [1]
    rec.stop()
    assert contents(tmp_path / "run_000.mcap") == [
        (TRAJ, ref0), *[(JS, m) for m in head], (CORR, correction(0)), *[(JS, m) for m in tail]]
    assert contents(tmp_path / "run_001.mcap") == [(TRAJ, ref1), (JS, first1)]


def test_routing_helpers_read_stamps_and_iterations_from_cdr():
    msg = js_at(12.345678901, 0.0)
    assert cdr_stamp_ns(serialize_message(msg)) == 12_345_678_901
    assert cdr_stamp_ns(serialize_message(Clock(clock=seconds_to_time(7.5)))) == 7_500_000_000
    assert cdr_stamp_ns(serialize_message(stamped_reference(0.0, 3.0))) == 3_000_000_000
    big_endian = b"\x00\x00\x00\x00" + struct.pack(">iI", 4, 25)
    assert cdr_stamp_ns(big_endian) == 4_000_000_025
    assert cdr_stamp_ns(b"\x00\x01\x00") is None and cdr_stamp_ns(b"junkjunkjunkjunk") is None
    two = report("a", iteration=3)
    two.status.append(report("b", other=1).status[0])  # a status without iteration is ignored
    assert diagnostics_iteration(serialize_message(two)) == 3
    two.status.append(report("c", iteration=4).status[0])  # disagreeing: no content routing
    assert diagnostics_iteration(serialize_message(two)) is None
    assert diagnostics_iteration(serialize_message(report("d", iteration="x"))) is None
    assert diagnostics_iteration(b"\x00\x01\x00\x00") is None


RECORDER_SCRIPT = """
import sys
from ilc_recording.recorder import main
sys.exit(main(sys.argv[1:]))
"""


def start_recorder(ros, tmp_path, *args: str) -> tuple[subprocess.Popen, dict]:
    """The recorder's command on ``tmp_path`` with ``args``, in a process of its own, and a
    source node's publishers (:func:`publishers`) once the two have matched."""
    proc = subprocess.Popen([sys.executable, "-c", RECORDER_SCRIPT, str(tmp_path), *args],
                            env=ros.env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        src = ros.add(rclpy.create_node("source", context=ros.context))
        pubs = publishers(src)
        assert ros.wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()), 10)
    except BaseException:
        proc.kill()
        print(proc.communicate(timeout=10)[0].decode())
        raise
    # our writers see the recorder's readers; give the recorder's readers time to match our
    # writers too (else reliable data is held back until a heartbeat, after the correction)
    time.sleep(0.5)
    return proc, pubs


def test_sigkill_loses_only_the_run_in_progress(ros, tmp_path):
    proc, pubs = start_recorder(ros, tmp_path, "--scenario", "kill", "--revision", "r9",
                                "--grace", "0.3")
    try:
        for it in range(2):  # the next reference follows the correction, as the planner's does
            publish_run(pubs, it, n_js=50)
            assert ros.wait_for(lambda it=it: (tmp_path / f"run_{it:03d}.mcap").exists())
        pubs[TRAJ].publish(reference(offset=2.0))
        for i in range(20):
            pubs[JS].publish(joint_state_msg(JOINTS, 0.001 * i, np.ones(2), np.ones(2),
                                             np.ones(2)))
        assert ros.wait_for(lambda: partial_path(tmp_path / "run_002.mcap").exists())
        time.sleep(0.1)
    finally:
        segments = mapped_segments(proc.pid)
        proc.send_signal(signal.SIGKILL)
        out = proc.communicate(timeout=10)[0].decode()
        remove_dead_segments(names=segments, min_age_s=0.0)  # what the SIGKILL left
        print(out)  # shown by pytest when the test fails
    assert proc.returncode == -signal.SIGKILL, out
    assert not (tmp_path / "run_002.mcap").exists()
    for it in range(2):
        path = tmp_path / f"run_{it:03d}.mcap"
        with RosbagsReader(path) as rb:
            counts = {c.topic: c.msgcount for c in rb.connections}
        assert counts == {TRAJ: 1, JS: 50, CORR: 1, DIAG: 1, CLOCK: 0}, path
        with BagReader(path) as br:
            assert br.metadata_record() == {
                "scenario": "kill", "iteration": str(it), "revision": "r9",
                "end_reason": "correction", "complete": "true", "message_count": "53"}
            first = next(br.messages([TRAJ])).message
        assert first.points[0].positions[0] == pytest.approx(float(it))


def test_sigint_finishes_the_open_run(ros, tmp_path):
    proc, pubs = start_recorder(ros, tmp_path, "--first-iteration", "4")
    try:
        pubs[TRAJ].publish(reference())
        for i in range(10):
            pubs[JS].publish(js_msg := joint_state_msg(JOINTS, 0.001 * i, np.ones(2),
                                                       np.ones(2), np.ones(2)))
        assert ros.wait_for(lambda: partial_path(tmp_path / "run_004.mcap").exists())
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=10)[0].decode()
        print(out)
    assert proc.returncode == 0, out
    with BagReader(tmp_path / "run_004.mcap") as br:
        assert br.metadata_record()["end_reason"] == "stopped"
        assert br.metadata_record()["complete"] == "false"
        assert br.topics[JS].message_count == 10
        assert list(br.messages([JS]))[-1].message == js_msg


def test_held_files_stay_open_for_late_metadata_until_released(ros, tmp_path):
    """An oracle computed after run 0 ended still reaches its file: hold_files defers the
    finish, update_metadata reaches the held file, release_files finishes it."""
    finished = []
    rec = ros.add(RunRecorder(tmp_path, context=ros.context, node_name="held",
                              on_run_finished=lambda p, m: finished.append((p.name, m))))
    rec.hold_files()
    feed(rec, [(TRAJ, stamped_reference(0.0, 100.0)), (JS, js_at(100.0, 0.0)),
               (CORR, correction(0)), (TRAJ, stamped_reference(1.0, 101.0)),
               (JS, js_at(101.0, 1.0))])
    assert rec.open_iterations == [1]  # run 0 ended, for the router
    assert finished == [] and (tmp_path / "run_000.mcap.part").is_file()
    rec.update_metadata({"oracle_duration_s": 1.25})
    rec.release_files()
    assert [(name, meta["oracle_duration_s"], meta["complete"]) for name, meta in finished] == \
        [("run_000.mcap", "1.25", "true")]
    assert not (tmp_path / "run_000.mcap.part").exists()
    feed(rec, [(JS, js_at(101.001, 1.0)), (CORR, correction(1)),
               (TRAJ, stamped_reference(2.0, 102.0)), (JS, js_at(102.0, 2.0))])
    assert [name for name, _ in finished] == ["run_000.mcap", "run_001.mcap"]  # at once again
    rec.stop()


def test_recorder_given_robot_parameters_records_the_robot_in_every_file(ros, tmp_path):
    """``ilc-record``'s way to name the robot: the ``robot.*`` parameters of a scenario file.
    Joint states in a driver's order with an extra joint; /tf at recording.tf_rate_hz of stamp
    time, each link's pose (chained) equal to forward kinematics; the ghost from the reference."""
    from ilc_recording.robot_view import REFERENCE_PREFIX
    from rclpy.parameter import Parameter
    from robot_path.link_frames import LinkFrames, LinkTransform, chain_poses
    from robot_path.robot_model import load_robot

    params = [Parameter("robot.description", Parameter.Type.STRING, "planar2"),
              Parameter("recording.tf_rate_hz", Parameter.Type.DOUBLE, 100.0)]
    rec = ros.add(RunRecorder(tmp_path, context=ros.context, node_name="robot_rec",
                              parameter_overrides=params))
    frames = LinkFrames(load_robot("planar2"))
    t = np.linspace(0.0, 0.4, 5)
    ref = reference_to_msg(JointReference(("joint1", "joint2"), t,
                                          np.column_stack([t, -t]), None, None))
    ref.header.stamp = seconds_to_time(100.05)
    names = ("joint2", "gripper", "joint1")
    states = {}
    sequence: list[tuple[str, object]] = [(TRAJ, ref)]
    for i in range(200):  # 0.2 s at 1 kHz
        stamp = 100.0 + 0.001 * i
        q = np.array([0.3 * np.sin(i / 30), 0.01 * i])  # joint1, joint2
        states[round(stamp * 1e9)] = q
        sequence.append((JS, joint_state_msg(names, stamp, np.array([q[1], 9.0, q[0]]),
                                             q, q)))
    sequence.append((CORR, correction(0)))
    feed(rec, sequence)
    rec.stop()

    store = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(tmp_path / "run_000.mcap") as rb:
        conns = {c.topic: c for c in rb.connections}
        assert conns["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
        got = [(c.topic, t, store.deserialize_cdr(raw, c.msgtype))
               for c, t, raw in rb.messages() if c.topic in ("/robot_description", "/tf",
                                                              "/tf_static", "/ilc/tool_path")]
    assert got[0][0] == "/robot_description" and '<link name="link1">' in got[0][2].data

    def transforms(msg):
        return [LinkTransform(x.header.frame_id, x.child_frame_id,
                              np.array([x.transform.translation.x, x.transform.translation.y,
                                        x.transform.translation.z]),
                              np.array([x.transform.rotation.x, x.transform.rotation.y,
                                        x.transform.rotation.z, x.transform.rotation.w]))
                for x in msg.transforms]

    static = [x for topic, _, m in got if topic == "/tf_static" for x in transforms(m)]
    moving = [m for topic, _, m in got if topic == "/tf"]
    assert len(moving) == 20  # 0.2 s of stamps at 100 Hz
    for m in moving:
        stamp = m.transforms[0].header.stamp.sec * 10**9 + m.transforms[0].header.stamp.nanosec
        poses = chain_poses(static + transforms(m), frames.root)
        for link, pose in frames.world_poses(states[stamp]).items():
            assert np.abs(poses[link].homogeneous - pose.homogeneous).max() < 1e-9, link
    last = chain_poses(static + transforms(moving[-1]), frames.root)
    ghost = frames.world_poses(np.array([0.14, -0.14]))  # 0.14 s after the reference starts
    for link, pose in ghost.items():
        assert np.abs(last[REFERENCE_PREFIX + link].homogeneous
                      - pose.homogeneous).max() < 1e-9, link

    (path,) = [m for topic, _, m in got if topic == "/ilc/tool_path"]  # the reference's
    assert path.header.frame_id == frames.root and len(path.poses) == 41  # 0.4 s at 100 Hz
    for k in (0, 17, 40):
        p = path.poses[k]
        stamp = p.header.stamp.sec * 10**9 + p.header.stamp.nanosec
        assert stamp == 100_050_000_000 + k * 10_000_000
        tool = frames.world_poses(np.array([0.01 * k, -0.01 * k]))["tool0"].translation
        assert np.abs([p.pose.position.x - tool[0], p.pose.position.y - tool[1],
                       p.pose.position.z - tool[2]]).max() < 1e-9


def test_an_approach_move_is_recorded_in_the_run_it_leads_to_and_starts_none(ros, tmp_path):
    """The planner's approach move before run 1 (``ilc_approach=1``) after correction 0: no run
    of its own (no ``run_001`` for it and ``run_001_1`` for the run), it opens run 1's file."""
    from ilc_ros_common.run_identity import approach_tag, iteration_tag

    finished = []
    rec = ros.add(RunRecorder(tmp_path, context=ros.context, grace=0.2, node_name="approach",
                              on_run_finished=lambda p, m: finished.append(p.name)))
    ref0, approach, ref1 = (stamped_reference(0.0, 10.0), stamped_reference(0.5, 11.0),
                            stamped_reference(1.0, 12.0))
    ref0.header.frame_id, ref1.header.frame_id = iteration_tag(0), iteration_tag(1)
    approach.header.frame_id = approach_tag(1)
    feed(rec, [(TRAJ, ref0), (JS, js_at(10.0, 0.0)), (CORR, correction(0)), (TRAJ, approach),
               (JS, js_at(11.0, 0.5)), (TRAJ, ref1), (JS, js_at(12.0, 1.0)),
               (CORR, correction(1))])
    rec.stop()
    assert finished == ["run_000.mcap", "run_001.mcap"]
    run1 = contents(tmp_path / "run_001.mcap")
    assert [m.header.frame_id for t, m in run1 if t == TRAJ] == [approach_tag(1),
                                                                 iteration_tag(1)]
