"""Run recorder node: one ROS 2 MCAP file per learning run (``ilc-record``).

Files: ``<output_dir>/run_<iteration:03d>.mcap`` (format in :mod:`ilc_recording.bag_io`), each
with the metadata record ``ilc_run`` = scenario, iteration, revision, ``end_reason``,
``complete``, ``message_count`` and any extra values given (e.g. ``scenario_params``).

Run boundaries and message routing (which message goes to which run, when a run's file is
finished, what happens to messages of no open run) are :class:`ilc_recording.run_router.RunRouter`;
this node classifies each received message (reference, correction, diagnostics, joint state,
clock, other) with the key the rules need (the reference's and joint states' ``header.stamp``,
the reference's ``ilc_iteration=<k>`` tag in ``header.frame_id``
(:mod:`ilc_ros_common.run_identity`), the model correction's ``iteration``, the diagnostics'
iteration value), feeds it to the router and
carries out the file actions it answers with. Start the recorder before the planner publishes
to get exact numbering (the correction topic is transient local, so a recorder started between
runs still learns the last iteration). An existing file is never overwritten: a second run with
the same iteration (a restarted learner) is written as ``run_<iteration:03d>_<k>.mcap``. An
approach move (a reference tagged ``ilc_approach=<k>``) is recorded but starts no run: it goes
where the router puts a message of no run (the run still waiting for its correction, else the
file of the run that follows, run k).

Given a robot (the ``robot`` argument, or the ``robot.*`` parameters with ``robot.description``
set, as in a scenario file), every file also carries the robot for a 3D viewer
(:mod:`ilc_recording.robot_channels`): ``/robot_description`` (the URDF), ``/tf_static`` and
``/tf`` (``tf2_msgs/TFMessage``) for every link from the recorded joint positions and for the
reference's ghost under ``reference/``, at most ``recording.tf_rate_hz`` per second of
joint-state stamps, and the reference's tool path (``/ilc/tool_path``, ``nav_msgs/Path``).
They are computed from the messages the file holds and logged at the log time of the message
they come from (the description at the file's first message).

Files are written as ``.mcap.part`` and renamed when finished, so killing the recorder (even
with SIGKILL) loses at most the runs still open (the one in progress, and the previous one until
its last messages are in); finished runs stay readable. :meth:`RunRecorder.hold_files` keeps
the files of ended runs open until :meth:`RunRecorder.release_files`, for metadata still to
come (the runner's oracle).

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
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_ros_common.conversions import msg_to_reference
from ilc_ros_common.diagnostics_contract import ITERATION_KEY
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.protocol_actions import write_log
from ilc_ros_common.run_identity import tagged_approach, tagged_iteration
from ilc_ros_common.speedups.cdr_header import cdr_frame_id, cdr_stamp_ns
from ilc_ros_common.subscriptions import subscribe_draining
from ilc_ros_common.topics import (
    CLOCK_TOPIC,
    CORRECTION_TOPIC,
    JOINT_STATES_TOPIC,
    LOOP_TOPICS,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from robot_path.params import ROBOT_PATH_PARAMS, ParamSpec, robot_from_params
from robot_path.robot_model import RobotModel
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ilc_recording.bag_io import BagError, BagWriter, run_metadata
from ilc_recording.bag_qos import TopicQos, qos_from_profile
from ilc_recording.msg_definitions import message_class, normalize_type_name, type_name_of
from ilc_recording.robot_channels import (
    DEFAULT_TF_RATE_HZ,
    DESCRIPTION_TOPIC,
    ROBOT_TOPICS,
    TF_STATIC_TOPIC,
    TOOL_PATH_TOPIC,
    RobotChannels,
    RunRobot,
)
from ilc_recording.ros_cli import split_ros_args
from ilc_recording.run_router import (
    DEFAULT_GRACE_S,
    DEFAULT_STAMP_TOLERANCE_S,
    Action,
    Finish,
    MessageKind,
    Open,
    RunRouter,
    Write,
)

LATCHED = qos_from_profile(TRAJECTORY_QOS)
#: What the simulator offers on /clock (rclpy's default publisher profile, depth 10).
CLOCK_QOS = TopicQos(history="keep_last", depth=10)
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
#: What a viewer's publishers offer on the robot's channels (robot_state_publisher's QoS).
ROBOT_QOS = {DESCRIPTION_TOPIC: LATCHED, TF_STATIC_TOPIC: LATCHED, TOOL_PATH_TOPIC: LATCHED,
             "/tf": TopicQos(history="keep_last", depth=100)}
#: The recorder's robot parameters: the robot.* of a scenario file, none by default.
RECORDER_ROBOT_PARAMS = tuple(
    ParamSpec(s.name, "", "robot whose links are recorded on /tf ('' = none): " + s.description)
    if s.name == "robot.description" else s
    for s in ROBOT_PATH_PARAMS if s.name.startswith("robot.") and s.name != "robot.effort_scale")
TF_RATE_PARAM = "recording.tf_rate_hz"


@dataclass(frozen=True)
class TopicSpec:
    """A topic to record: name (relative names resolve in the recorder's namespace),
    ``pkg/msg/Type`` and the QoS its publishers offer by contract (:mod:`ilc_ros_common.topics`)."""

    name: str
    type_name: str
    qos: TopicQos = field(default_factory=TopicQos)


DEFAULT_TOPICS: tuple[TopicSpec, ...] = (
    *(TopicSpec(topic, type_name_of(msg_class), qos_from_profile(qos))
      for topic, msg_class, qos in LOOP_TOPICS),
    TopicSpec(CLOCK_TOPIC, CLOCK_TYPE, CLOCK_QOS),
)


def subscription_qos(spec: TopicQos) -> QoSProfile:
    """What the recorder requests for a topic offered with ``spec``: same reliability and
    durability (so it matches and gets latched messages), keep-all history (drops nothing)."""
    profile = spec.to_profile()
    profile.history = HistoryPolicy.KEEP_ALL
    return profile


def diagnostics_iteration(data: bytes) -> int | None:
    """The ``iteration`` value the statuses of a serialized DiagnosticArray agree on (statuses
    without one are ignored); None if none has one, they disagree or the bytes do not
    deserialize."""
    try:
        msg = deserialize_message(data, DiagnosticArray)
        found = {int(kv.value) for st in msg.status for kv in st.values
                 if kv.key == ITERATION_KEY}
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


class RunRecorder(Node):
    """Records ``topics`` into one MCAP per run under ``output_dir`` (see module docstring).

    Parameters (ROS, defaults from the arguments): ``output_dir``, ``scenario``, ``revision``,
    ``first_iteration``, ``compression``, ``grace`` (s of wall time an overtaken run waits for
    its correction, and a corrected one for its last joint states), ``stamp_tolerance`` (s),
    ``recording.tf_rate_hz`` (Hz) and, without ``robot``, the ``robot.*`` parameters.
    ``robot``: the robot whose links every file carries (None: the ``robot.*`` parameters', or
    none if ``robot.description`` is empty).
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
                 robot: RobotModel | None = None, tf_rate_hz: float = DEFAULT_TF_RATE_HZ,
                 node_name: str = "run_recorder", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self.output_dir = Path(self.declare_parameter("output_dir", str(output_dir)).value)
        self.scenario = str(self.declare_parameter("scenario", scenario).value)
        self.revision = str(self.declare_parameter("revision", revision).value)
        self.compression = str(self.declare_parameter("compression", compression).value)
        grace = float(self.declare_parameter("grace", float(grace)).value)
        tolerance = float(self.declare_parameter("stamp_tolerance", float(stamp_tolerance)).value)
        self.router: RunRouter[tuple[str, bytes, int]] = RunRouter(
            first_iteration=int(self.declare_parameter("first_iteration",
                                                       int(first_iteration)).value),
            grace_s=grace, stamp_tolerance_s=tolerance)
        self.extra_metadata = {str(k): str(v) for k, v in (metadata or {}).items()}
        self.on_run_finished = on_run_finished
        tf_rate_hz = float(self.declare_parameter(TF_RATE_PARAM, float(tf_rate_hz)).value)
        if robot is None:
            params = declare_specs(self, RECORDER_ROBOT_PARAMS)
            if params["robot.description"]:
                robot = robot_from_params(params)
        self.robot = None if robot is None else RobotChannels(robot, tf_rate_hz)
        self._robots: dict[int, RunRobot] = {}  # router file number -> its robot messages
        self.output_dir.mkdir(parents=True, exist_ok=True)

        self._specs: dict[str, TopicSpec] = {}
        for spec in topics:
            resolved = self.resolve_topic_name(spec.name)
            if resolved in self._specs:
                raise ValueError(f"topic '{resolved}' is listed twice for recording")
            self._specs[resolved] = replace(spec, type_name=normalize_type_name(spec.type_name))
        if self.robot is not None:
            clash = sorted(set(ROBOT_TOPICS) & set(self._specs))
            if clash:
                raise ValueError(f"topics {clash} are the recorded robot's; not recorded twice")
        self.trajectory_topic = self.resolve_topic_name(trajectory_topic)
        self.joint_states_topic = self.resolve_topic_name(JOINT_STATES_TOPIC)
        self.correction_topic = self.resolve_topic_name(correction_topic)
        for role, name in (("trajectory", self.trajectory_topic),
                           ("correction", self.correction_topic)):
            if name not in self._specs:
                raise ValueError(f"{role} topic '{name}' is not among the recorded topics "
                                 f"{sorted(self._specs)}")

        self._lock = threading.Lock()
        self._writers: dict[int, tuple[str, BagWriter]] = {}  # router file number -> (stem, file)
        self._held: list[Finish] | None = None  # finishes deferred by hold_files
        self._subs = []
        for name, spec in self._specs.items():
            if name == self.trajectory_topic:  # references from volatile publishers too
                self._subs += create_open_subscription(
                    self, message_class(spec.type_name), name, partial(self.record, name),
                    subscription_qos(spec.qos), raw=True)
            else:
                self._subs.append(subscribe_draining(
                    self, message_class(spec.type_name), name, partial(self.record, name),
                    subscription_qos(spec.qos), raw=True))
        self._grace_timer = self.create_timer(0.1, self.expire_runs,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {sorted(self._specs)} into {self.output_dir}")

    @property
    def open_iterations(self) -> list[int]:
        """Iterations of the open runs, oldest first."""
        with self._lock:
            return self.router.open_iterations

    def update_metadata(self, values: Mapping[str, object]) -> None:
        """Add ``values`` (converted with ``str``) to the ``ilc_run`` record of every file not
        finished yet, open ones included (the record is written when a file is finished)."""
        extra = {str(k): str(v) for k, v in values.items()}
        with self._lock:
            self.extra_metadata.update(extra)
            for _stem, writer in self._writers.values():
                writer.metadata.update(extra)

    def hold_files(self) -> None:
        """Keep the files of ended runs open (not finished, ``.mcap.part``) until
        :meth:`release_files` or :meth:`stop`: metadata still to come (:meth:`update_metadata`)
        then reaches every run, also in an experiment shorter than its computation."""
        with self._lock:
            if self._held is None:
                self._held = []

    def release_files(self) -> None:
        """Finish the files held since :meth:`hold_files` and finish ended runs at once again."""
        with self._lock:
            self._release()

    def _release(self) -> None:
        held, self._held = self._held or [], None
        for action in held:
            self._finish(action)

    def run_recorded(self, iteration: int, until_ns: int) -> bool:
        """True once run ``iteration`` has its model correction and the joint states up to stamp
        ``until_ns`` (ns) are recorded, or its file finished complete."""
        with self._lock:
            return self.router.run_recorded(iteration, until_ns)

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
        calls; log time default: the node clock now) where the run rules say."""
        stamp = self._now_ns() if log_time_ns is None else int(log_time_ns)
        kind, key = self._classify(topic, data)
        with self._lock:
            try:
                tag = (tagged_iteration(cdr_frame_id(data))
                       if kind is MessageKind.REFERENCE else None)
                self._apply(self.router.route(kind, key, (topic, data, stamp), time.monotonic(),
                                              tag=tag))
            except (OSError, BagError) as exc:  # e.g. disk full: report, keep the node alive
                self.get_logger().error(f"recording {topic} into {self.output_dir} failed: "
                                        f"{exc}")

    def _now_ns(self) -> int:
        """The node clock now, ns: system time read directly unless sim time is active (the
        same time, without rclpy's Time object: a few microseconds on every message)."""
        clock = self.get_clock()
        return clock.now().nanoseconds if clock.ros_time_is_active else time.time_ns()

    def _classify(self, topic: str, data: bytes) -> tuple[MessageKind, int | None]:
        """The routing kind of a message on ``topic`` and its key (see :class:`MessageKind`)."""
        if topic == self.trajectory_topic:
            if tagged_approach(cdr_frame_id(data)) is not None:  # recorded, but not a run
                return MessageKind.OTHER, None
            return MessageKind.REFERENCE, cdr_stamp_ns(data)
        if topic == self.correction_topic:
            try:
                return (MessageKind.CORRECTION,
                        int(deserialize_message(data, ModelCorrectionMsg).iteration))
            except Exception as exc:  # recorded anyway; it just cannot end a run
                self.get_logger().error(f"model correction does not deserialize: {exc}")
                return MessageKind.CORRECTION, None
        type_name = self._specs[topic].type_name
        if type_name == JOINT_STATE_TYPE:
            return MessageKind.JOINT_STATE, cdr_stamp_ns(data)
        if type_name == CLOCK_TYPE:
            return MessageKind.CLOCK, cdr_stamp_ns(data)
        if type_name == DIAGNOSTICS_TYPE:
            return MessageKind.DIAGNOSTICS, diagnostics_iteration(data)
        return MessageKind.OTHER, None

    def _apply(self, actions: list[Action]) -> None:
        """Carry out the router's actions in order (call with the lock held)."""
        for action in actions:
            if isinstance(action, Write):
                self._write(action.file, *action.payload)
            elif isinstance(action, Open):
                writer = self._open(action.stem, action.iteration)
                self._writers[action.file] = (action.stem, writer)
                if self.robot is not None:
                    self._robots[action.file] = self.robot.run()
                if action.stem.startswith("run_"):
                    self.get_logger().info(f"run {action.iteration} started: {writer.path}")
            elif isinstance(action, Finish):
                if self._held is not None:
                    self._held.append(action)
                else:
                    self._finish(action)
            else:
                write_log(self.get_logger(), action)

    def _write(self, file: int, topic: str, data: bytes, log_time_ns: int) -> None:
        """Write one message into router file ``file`` with the robot's messages it gives."""
        writer = self._writers[file][1]
        robot = self._robots.get(file)
        if robot is None:
            writer.write(topic, data, log_time_ns)
            return
        if not robot.started:
            for name, extra in robot.start():
                writer.write(name, extra, log_time_ns)
        writer.write(topic, data, log_time_ns)
        try:
            if topic == self.trajectory_topic:
                ref = msg_to_reference(deserialize_message(data, JointTrajectory))
                for name, extra in robot.on_reference(ref, cdr_stamp_ns(data) or 0):
                    writer.write(name, extra, log_time_ns)
            elif topic == self.joint_states_topic:
                stamp = cdr_stamp_ns(data)
                if stamp is not None and robot.due(stamp):
                    msg = deserialize_message(data, JointState)
                    for name, extra in robot.on_joint_state(stamp, msg.name, msg.position):
                        writer.write(name, extra, log_time_ns)
        except Exception as exc:  # a malformed reference or joint state: recorded, not in 3D
            self.get_logger().warning(f"{topic}: not shown in the recorded 3D view: {exc}",
                                      throttle_duration_sec=5.0)

    def expire_runs(self) -> None:
        """Finish the runs whose grace expired (called by a steady-clock timer)."""
        with self._lock:
            try:
                self._apply(self.router.expire(time.monotonic()))
            except (OSError, BagError) as exc:
                self.get_logger().error(f"finishing a run in {self.output_dir} failed: {exc}")

    def _open(self, stem: str, iteration: int) -> BagWriter:
        path = unique_run_path(self.output_dir, stem)
        meta = run_metadata(self.scenario, iteration, self.revision, **self.extra_metadata)
        writer = BagWriter(path, metadata=meta, compression=self.compression)
        for name, spec in self._specs.items():
            writer.add_topic(name, spec.type_name, self._offered_qos(name))
        if self.robot is not None:
            for name, type_name in ROBOT_TOPICS.items():
                writer.add_topic(name, type_name, ROBOT_QOS[name])
        return writer

    def _finish(self, action: Finish) -> None:
        stem, writer = self._writers.pop(action.file)
        self._robots.pop(action.file, None)
        writer.metadata.update(end_reason=str(action.reason),
                               complete=str(action.complete).lower(),
                               message_count=str(writer.message_count))
        path = writer.finish()
        if not stem.startswith("run_"):  # the pending file: not a run
            return
        self.get_logger().info(f"run {action.iteration} written to {path} "
                               f"({writer.message_count} messages, {action.reason})")
        if self.on_run_finished is not None:
            self.on_run_finished(path, dict(writer.metadata))

    def stop(self) -> None:
        """Finish the held files and the open runs and write the kept messages; idempotent."""
        with self._lock:
            self._release()
            self._apply(self.router.stop())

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
