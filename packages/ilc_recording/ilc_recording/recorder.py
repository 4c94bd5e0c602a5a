"""Run recorder node: one ROS 2 MCAP file per learning run (``ilc-record``).

Files: ``<output_dir>/run_<iteration:03d>.mcap`` (format in :mod:`ilc_recording.bag_io`), each
with the metadata record ``ilc_run`` = scenario, iteration, revision, ``end_reason``,
``complete``, ``message_count`` and any extra values given (e.g. ``scenario_params``).

Run boundaries and message routing (several runs can be open at once):

* A run starts when a reference arrives on the trajectory topic; the reference is part of the
  run it starts, and its ``header.stamp`` is the run's start time S (zero: unknown). Its
  iteration is the ``ilc_iteration=<k>`` tag in its ``header.frame_id``
  (:mod:`robot_path.run_identity`; a repeated run gets ``run_<k>_1.mcap``), else the
  ``data_offset`` of the last model correction seen plus one
  (``first_iteration`` before any correction; the correction topic is transient local, so a
  recorder started between runs still learns it), or the previous run's iteration plus one if
  that is larger. Start the recorder before the planner publishes to get exact numbering.
* A run is complete when the model correction tied to it (``data_offset`` == its iteration)
  has arrived (``end_reason: correction``, ``complete: true``). Its file is finished once its
  last joint states are in too: when a joint state is routed to a newer run (joint states
  arrive in stamp order, so none of its own is still on the way), else once ``grace`` s
  (wall) pass after the correction without a message of its own, or at stop. The recorder
  may lag behind the learner on the 1 kHz joint states, so samples the learner used can
  arrive after its correction.
* The next reference can arrive before the correction (learner and planner are different
  publishers, so the planner's reference i+1, sent on receipt of correction i, can overtake
  it). The older run then stays open while the new one records, until its correction arrives,
  a correction of a later iteration arrives (they come in order from one learner), or
  ``grace`` s (wall) pass without a message of its own (``superseded``, ``complete: false``).
* Each message goes to one file, by content where that is unambiguous:

  - model correction: the open run whose iteration is its ``data_offset``;
  - ``diagnostic_msgs/DiagnosticArray``: the open run whose iteration is the statuses'
    ``iteration`` value (all statuses that have one must agree); a value above every open run's
    iteration belongs to a run not started yet (kept for the next run);
  - ``sensor_msgs/JointState`` (``header.stamp``) and ``rosgraph_msgs/Clock`` (its time) at
    time t: the newest open run with S <= t + ``stamp_tolerance`` (or with unknown S), else the
    oldest open run; so run i keeps its samples after S_i + duration (post-roll, idle) until
    the next run's start;
  - everything else, and messages whose content names no open run: the newest open run still
    waiting for its correction, else kept for the next run.

  Messages kept for the next run (e.g. those between one run's file and the next reference)
  are routed again when it starts (they open its file, unless they name a still later run),
  so no recorded message is lost; those still kept at stop go to
  ``pending_<next iteration:03d>.mcap``. Stopping finishes every open run
  (``stopped``, or ``correction`` if its correction is in).
* An existing file is never overwritten: a second run with the same iteration (a restarted
  learner) is written as ``run_<iteration:03d>_<k>.mcap``.

Files are written as ``.mcap.part`` and renamed when finished, so killing the recorder (even
with SIGKILL) loses at most the runs still open (the one in progress, and the previous one until
its last messages are in); finished runs stay readable.

Log time of each message = the node clock at receipt (ns; system time unless use_sim_time).
Messages are recorded as the serialized bytes of raw subscriptions (never re-serialized); the
stamps used for routing are read from the CDR bytes (:func:`cdr_stamp_ns`). Topic names and the
QoS their publishers offer by contract come from :mod:`ilc_ros_common.topics`. The offered QoS
recorded per topic is what the topic's publishers offer (ROS graph) when any is discovered at
run start, with history/depth taken from the topic spec (the graph does not report them), else
the spec's profile. The recorder subscribes with the spec's reliability and durability and
keep-all history: ``/diagnostics`` is transient local, so diagnostics of volatile publishers
(plain diagnostic tools) are not recorded. The reference is also taken from volatile publishers
(:func:`ilc_ros_common.open_subscription.create_open_subscription`: each publication once).
"""

from __future__ import annotations

import argparse
import struct
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.topics import (
    CLOCK_TOPIC,
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_QOS,
    JOINT_STATES_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from robot_path.run_identity import tagged_iteration
from std_msgs.msg import Float64MultiArray

from ilc_recording.bag_io import BagError, BagWriter, run_metadata
from ilc_recording.bag_qos import TopicQos, qos_from_profile
from ilc_recording.msg_definitions import message_class, normalize_type_name
from ilc_recording.ros_cli import split_ros_args

LATCHED = qos_from_profile(TRAJECTORY_QOS)
#: What the simulator offers on /clock (rclpy's default publisher profile, depth 10).
CLOCK_QOS = TopicQos(history="keep_last", depth=10)
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
DEFAULT_GRACE_S = 2.0
DEFAULT_STAMP_TOLERANCE_S = 0.01
_CDR_ENDIAN = {b"\x00\x00": ">", b"\x00\x01": "<"}  # CDR_BE, CDR_LE encapsulation ids


@dataclass(frozen=True)
class TopicSpec:
    """A topic to record: name (relative names resolve in the recorder's namespace),
    ``pkg/msg/Type`` and the QoS its publishers offer by contract (DESIGN.md section 3)."""

    name: str
    type_name: str
    qos: TopicQos = field(default_factory=TopicQos)


DEFAULT_TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(TRAJECTORY_TOPIC, "trajectory_msgs/msg/JointTrajectory", LATCHED),
    TopicSpec(JOINT_STATES_TOPIC, JOINT_STATE_TYPE, qos_from_profile(JOINT_STATES_QOS)),
    TopicSpec(CORRECTION_TOPIC, "std_msgs/msg/Float64MultiArray",
              qos_from_profile(CORRECTION_QOS)),
    TopicSpec(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE, qos_from_profile(DIAGNOSTICS_QOS)),
    TopicSpec(CLOCK_TOPIC, CLOCK_TYPE, CLOCK_QOS),
)


def subscription_qos(spec: TopicQos) -> QoSProfile:
    """What the recorder requests for a topic offered with ``spec``: same reliability and
    durability (so it matches and gets latched messages), keep-all history (drops nothing)."""
    profile = spec.to_profile()
    profile.history = HistoryPolicy.KEEP_ALL
    return profile


def cdr_stamp_ns(data: bytes) -> int | None:
    """Time (ns) in the first field of a CDR message whose first field is a
    ``builtin_interfaces/Time`` (any message starting with a ``std_msgs/Header``, and
    ``rosgraph_msgs/Clock``); None if the bytes are not CDR or too short."""
    endian = _CDR_ENDIAN.get(bytes(data[:2]))
    if endian is None or len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from(f"{endian}iI", data, 4)
    return sec * 1_000_000_000 + nanosec


def cdr_frame_id(data: bytes) -> str:
    """``header.frame_id`` of a CDR message starting with a ``std_msgs/Header`` ('' if the
    bytes are not CDR or too short)."""
    endian = _CDR_ENDIAN.get(bytes(data[:2]))
    if endian is None or len(data) < 16:
        return ""
    (n,) = struct.unpack_from(f"{endian}I", data, 12)
    raw = bytes(data[16:16 + n])
    return raw.rstrip(b"\x00").decode("utf-8", "replace") if len(raw) == n else ""


def diagnostics_iteration(data: bytes) -> int | None:
    """The ``iteration`` value the statuses of a serialized DiagnosticArray agree on (statuses
    without one are ignored); None if none has one, they disagree or the bytes do not
    deserialize."""
    try:
        msg = deserialize_message(data, DiagnosticArray)
        found = {int(kv.value) for st in msg.status for kv in st.values if kv.key == "iteration"}
    except Exception:  # not a DiagnosticArray, or a non-integer value: no content routing
        return None
    return found.pop() if len(found) == 1 else None


def unique_run_path(directory: Path, stem: str) -> Path:
    """``<directory>/<stem>.mcap``, or ``<stem>_<k>.mcap`` with the smallest free k >= 1
    (a ``.part`` file counts as taken)."""
    k = 0
    while True:
        name = stem if k == 0 else f"{stem}_{k}"
        path = directory / f"{name}.mcap"
        if not path.exists() and not path.with_name(path.name + ".part").exists():
            return path
        k += 1


@dataclass
class _OpenRun:
    """A run file being written: iteration, reference start S (ns, None if stamp 0), whether
    its correction is in, joint states routed to it, and the wall deadline (monotonic s) set
    when it was overtaken by the next reference or got its correction."""

    iteration: int
    writer: BagWriter
    start_ns: int | None
    corrected: bool = False
    joint_states: int = 0
    deadline: float | None = None


class RunRecorder(Node):
    """Records ``topics`` into one MCAP per run under ``output_dir`` (see module docstring).

    Parameters (ROS, defaults from the arguments): ``output_dir``, ``scenario``, ``revision``,
    ``first_iteration``, ``compression``, ``grace`` (s of wall time an overtaken run waits for
    its correction, and a corrected one for its last joint states), ``stamp_tolerance`` (s).
    ``metadata``: extra values written into every file's ``ilc_run`` record (converted with
    ``str``). ``on_run_finished(path, metadata)`` is called after each file is complete.
    """

    def __init__(self, output_dir: str | Path = "runs", *, scenario: str = "",
                 revision: str = "", topics: Sequence[TopicSpec] = DEFAULT_TOPICS,
                 trajectory_topic: str = TRAJECTORY_TOPIC,
                 correction_topic: str = CORRECTION_TOPIC, first_iteration: int = 0,
                 compression: str = "zstd", metadata: Mapping[str, object] | None = None,
                 grace: float = DEFAULT_GRACE_S,
                 stamp_tolerance: float = DEFAULT_STAMP_TOLERANCE_S,
                 on_run_finished: Callable[[Path, dict[str, str]], None] | None = None,
                 node_name: str = "run_recorder", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self.output_dir = Path(self.declare_parameter("output_dir", str(output_dir)).value)
        self.scenario = str(self.declare_parameter("scenario", scenario).value)
        self.revision = str(self.declare_parameter("revision", revision).value)
        self._next_iteration = int(
            self.declare_parameter("first_iteration", int(first_iteration)).value)
        self.compression = str(self.declare_parameter("compression", compression).value)
        self.grace = float(self.declare_parameter("grace", float(grace)).value)
        tolerance = float(self.declare_parameter("stamp_tolerance", float(stamp_tolerance)).value)
        if not (self.grace >= 0.0 and tolerance >= 0.0):
            raise ValueError(f"grace {self.grace} s and stamp_tolerance {tolerance} s must be "
                             ">= 0")
        self._tolerance_ns = round(tolerance * 1e9)
        self.extra_metadata = {str(k): str(v) for k, v in (metadata or {}).items()}
        self.on_run_finished = on_run_finished
        self.output_dir.mkdir(parents=True, exist_ok=True)

        self._specs: dict[str, TopicSpec] = {}
        for spec in topics:
            resolved = self.resolve_topic_name(spec.name)
            if resolved in self._specs:
                raise ValueError(f"topic '{resolved}' is listed twice for recording")
            self._specs[resolved] = replace(spec, type_name=normalize_type_name(spec.type_name))
        self.trajectory_topic = self.resolve_topic_name(trajectory_topic)
        self.correction_topic = self.resolve_topic_name(correction_topic)
        for role, name in (("trajectory", self.trajectory_topic),
                           ("correction", self.correction_topic)):
            if name not in self._specs:
                raise ValueError(f"{role} topic '{name}' is not among the recorded topics "
                                 f"{sorted(self._specs)}")

        self._lock = threading.Lock()
        self._runs: list[_OpenRun] = []  # oldest first
        self._iteration: int | None = None
        self._pending: list[tuple[str, bytes, int]] = []
        self.finished_runs: list[Path] = []
        self._subs = []
        for name, spec in self._specs.items():
            if name == self.trajectory_topic:  # references from volatile publishers too
                self._subs += create_open_subscription(
                    self, message_class(spec.type_name), name, partial(self.record, name),
                    subscription_qos(spec.qos), raw=True)
            else:
                self._subs.append(self.create_subscription(
                    message_class(spec.type_name), name, partial(self.record, name),
                    subscription_qos(spec.qos), raw=True))
        self._grace_timer = self.create_timer(0.1, self.expire_runs,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {sorted(self._specs)} into {self.output_dir}")

    @property
    def recording(self) -> bool:
        """True while a run file is open."""
        return bool(self._runs)

    @property
    def open_iterations(self) -> list[int]:
        """Iterations of the open runs, oldest first."""
        with self._lock:
            return [r.iteration for r in self._runs]

    @property
    def current_iteration(self) -> int | None:
        """Iteration of the newest run (open or not; None before the first run)."""
        return self._iteration

    def _offered_qos(self, topic: str) -> list[TopicQos]:
        spec = self._specs[topic].qos
        offered = []
        for info in self.get_publishers_info_by_topic(topic):
            q = qos_from_profile(info.qos_profile)
            if q.history in ("unknown", "system_default"):
                q = replace(q, history=spec.history, depth=spec.depth)
            offered.append(q)
        return offered or [spec]

    def record(self, topic: str, data: bytes, log_time_ns: int | None = None) -> None:
        """Record the CDR bytes of one message on recorded ``topic`` (what each subscription
        calls; log time default: the node clock now) and apply the run rules."""
        stamp = self.get_clock().now().nanoseconds if log_time_ns is None else int(log_time_ns)
        with self._lock:
            try:
                self._expire(time.monotonic())
                if topic == self.trajectory_topic:
                    self._start_run(cdr_stamp_ns(data), tagged_iteration(cdr_frame_id(data)))
                    self._runs[-1].writer.write(topic, data, stamp)
                elif topic == self.correction_topic:
                    self._on_correction(data, stamp)
                else:
                    self._write_routed(topic, data, stamp)
            except (OSError, BagError) as exc:  # e.g. disk full: report, keep the node alive
                self.get_logger().error(f"recording {topic} into {self.output_dir} failed: "
                                        f"{exc}")

    def _by_iteration(self, k: int | None) -> _OpenRun | None:
        """The newest open run of iteration ``k`` (a repeated run is newer than its first try)."""
        return next((r for r in reversed(self._runs) if r.iteration == k), None)

    def _uncorrected(self) -> _OpenRun | None:
        """Newest open run still waiting for its correction (None: kept for the next run)."""
        return next((r for r in reversed(self._runs) if not r.corrected), None)

    def _write_routed(self, topic: str, data: bytes, stamp: int) -> None:
        """Write a message that is neither reference nor correction where it belongs."""
        type_name = self._specs[topic].type_name
        run = None
        t = cdr_stamp_ns(data) if type_name in (JOINT_STATE_TYPE, CLOCK_TYPE) else None
        if t is not None and self._runs:
            run = next((r for r in reversed(self._runs)
                        if r.start_ns is None or t + self._tolerance_ns >= r.start_ns),
                       self._runs[0])
        elif type_name == DIAGNOSTICS_TYPE and self._runs:
            k = diagnostics_iteration(data)
            run = self._by_iteration(k)
            if run is None and k is not None and k > self._runs[-1].iteration:
                self._pending.append((topic, data, stamp))  # a run not started yet
                return
        if run is None:
            run = self._uncorrected()
        if run is None:
            self._pending.append((topic, data, stamp))
            return
        run.writer.write(topic, data, stamp)
        if run.deadline is not None:
            # Grace counts from the run's last own message: a recorder lagging the 1 kHz stream
            # (the simulator runs faster than real time) must not close a run mid-tail.
            run.deadline = time.monotonic() + self.grace
        if type_name == JOINT_STATE_TYPE:
            run.joint_states += 1
            for older in [r for r in self._runs if r.corrected and r.iteration < run.iteration]:
                self._finish_run(older, "correction", complete=True)  # its samples are in

    def _on_correction(self, data: bytes, stamp: int) -> None:
        try:
            k = int(deserialize_message(data, Float64MultiArray).layout.data_offset)
        except Exception as exc:  # recorded anyway; it just cannot end a run
            self.get_logger().error(f"model correction does not deserialize: {exc}")
            k = None
        run = self._by_iteration(k)
        if run is None:
            target = self._uncorrected()
            if target is None:
                self._pending.append((self.correction_topic, data, stamp))
            else:
                target.writer.write(self.correction_topic, data, stamp)
                self.get_logger().warning(f"model correction for iteration {k} during run "
                                          f"{target.iteration}, which stays open")
        else:
            for older in [r for r in self._runs
                          if r.iteration < run.iteration and not r.corrected]:
                self._finish_run(older, "superseded", complete=False)
            run.writer.write(self.correction_topic, data, stamp)
            run.corrected = True
            if any(r.joint_states for r in self._runs if r.iteration > run.iteration):
                self._finish_run(run, "correction", complete=True)
            else:
                run.deadline = time.monotonic() + self.grace
        if k is not None:
            self._next_iteration = max(self._next_iteration, k + 1)

    def _start_run(self, start_ns: int | None, tagged: int | None = None) -> None:
        prev = self._runs[-1] if self._runs else None
        if prev is not None and not prev.corrected:
            prev.deadline = time.monotonic() + self.grace
            self.get_logger().info(f"run {prev.iteration}: next reference before its model "
                                   f"correction; waiting up to {self.grace:g} s for it")
        self._expire(time.monotonic())
        iteration = self._next_iteration if tagged is None else tagged
        self._next_iteration = max(self._next_iteration, iteration + 1)
        self._iteration = iteration
        run = _OpenRun(iteration, self._open(f"run_{iteration:03d}", iteration),
                       start_ns or None)
        self._runs.append(run)
        pending, self._pending = self._pending, []
        for topic, data, stamp in pending:  # routed again: some may be a later run's
            self._write_routed(topic, data, stamp)
        self.get_logger().info(f"run {iteration} started: {run.writer.path}")

    def _expire(self, now: float) -> None:
        for run in [r for r in self._runs if r.deadline is not None and r.deadline <= now]:
            if run.corrected:
                self._finish_run(run, "correction", complete=True)
            else:
                self.get_logger().warning(f"run {run.iteration}: no model correction within "
                                          f"{self.grace:g} s of the next reference")
                self._finish_run(run, "superseded", complete=False)

    def expire_runs(self) -> None:
        """Finish the runs whose grace expired (called by a steady-clock timer)."""
        with self._lock:
            try:
                self._expire(time.monotonic())
            except (OSError, BagError) as exc:
                self.get_logger().error(f"finishing a run in {self.output_dir} failed: {exc}")

    def _open(self, stem: str, iteration: int) -> BagWriter:
        path = unique_run_path(self.output_dir, stem)
        meta = run_metadata(self.scenario, iteration, self.revision, **self.extra_metadata)
        writer = BagWriter(path, metadata=meta, compression=self.compression)
        for name, spec in self._specs.items():
            writer.add_topic(name, spec.type_name, self._offered_qos(name))
        return writer

    def _finish_run(self, run: _OpenRun, reason: str, complete: bool) -> None:
        self._runs.remove(run)
        writer = run.writer
        writer.metadata.update(end_reason=reason, complete=str(complete).lower(),
                               message_count=str(writer.message_count))
        path = writer.finish()
        self.finished_runs.append(path)
        self.get_logger().info(f"run {run.iteration} written to {path} "
                               f"({writer.message_count} messages, {reason})")
        if self.on_run_finished is not None:
            self.on_run_finished(path, dict(writer.metadata))

    def stop(self) -> None:
        """Finish the open runs and write the pending messages; idempotent."""
        with self._lock:
            for run in list(self._runs):
                if run.corrected:
                    self._finish_run(run, "correction", complete=True)
                else:
                    self._finish_run(run, "stopped", complete=False)
            if self._pending:
                writer = self._open(f"pending_{self._next_iteration:03d}", self._next_iteration)
                for topic, data, stamp in self._pending:
                    writer.write(topic, data, stamp)
                self._pending.clear()
                writer.metadata.update(end_reason="stopped", complete="false",
                                       message_count=str(writer.message_count))
                self.finished_runs.append(writer.finish())

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()


def _topic_spec(text: str) -> TopicSpec:
    name, sep, type_name = text.rpartition(":")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME:pkg/msg/Type")
    return TopicSpec(name, type_name)


def _key_value(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"'{text}' is not KEY=VALUE")
    return key, value


def main(argv: Sequence[str] | None = None) -> int:
    """``ilc-record OUTPUT_DIR [--scenario S] [--revision R] [--first-iteration N]
    [--grace S] [--metadata KEY=VALUE ...] [--topic NAME:pkg/msg/Type ...]``; stops
    on SIGINT/SIGTERM, finishing the open runs."""
    argv = list(sys.argv if argv is None else ["ilc-record", *argv])
    parser = argparse.ArgumentParser(prog="ilc-record", description=__doc__.splitlines()[0])
    parser.add_argument("output_dir")
    parser.add_argument("--scenario", default="")
    parser.add_argument("--revision", default="")
    parser.add_argument("--first-iteration", type=int, default=0)
    parser.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    parser.add_argument("--grace", type=float, default=DEFAULT_GRACE_S, metavar="S",
                        help="wall s a run waits for its correction once overtaken, and for "
                             "its last joint states once corrected")
    parser.add_argument("--metadata", type=_key_value, action="append", default=[],
                        metavar="KEY=VALUE", help="extra value of every file's ilc_run record")
    parser.add_argument("--topic", type=_topic_spec, action="append", default=[],
                        help="extra topic NAME:pkg/msg/Type (reliable, volatile)")
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)

    return run_node(lambda: RunRecorder(args.output_dir, scenario=args.scenario,
                                        revision=args.revision,
                                        topics=(*DEFAULT_TOPICS, *args.topic),
                                        first_iteration=args.first_iteration,
                                        compression=args.compression, grace=args.grace,
                                        metadata=dict(args.metadata)),
                    ros_args, prog="ilc-record")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
