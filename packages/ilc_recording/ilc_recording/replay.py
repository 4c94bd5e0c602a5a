"""Bag player node and ``ilc-replay`` command: publish recorded topics as ``ros2 bag play`` does.

``ilc-replay BAG [--rate F] [--topics T ...] [--remap OLD:=NEW ...] [--loop] [--clock [HZ]]
[--start-offset S] [--delay S] [--wait-for-subscribers [N]] [--wait-for-nodes NAMES]
[--wait-timeout S] [--wait-for-all-acked S] [--qos-profile-overrides-path FILE]``

* BAG: an MCAP file, a rosbag2 directory (``metadata.yaml`` + ``.mcap``/``.db3``, e.g. written
  by ``rosbags``) or a ``.db3`` file (:class:`ilc_recording.bag_io.BagReader`).
* Timing: message k is published at ``(log_time_k - log_time_first) / rate`` seconds after the
  start (monotonic clock); ``--start-offset S`` skips the first S seconds of the bag.
* QoS: each topic is offered with its recorded ``offered_qos_profiles``
  (:func:`ilc_recording.bag_qos.playback_qos`; transient local stays transient local, so a late
  subscriber still gets the reference). A bag without QoS for a topic (e.g. written by another
  tool) gets the project's QoS on the project's topics (:data:`PROJECT_QOS`, from
  ``ilc_ros_common.topics``), reliable/volatile keep-last 10 on others.
  ``--qos-profile-overrides-path FILE`` (``ros2 bag play``'s YAML: topic -> policies) overrides
  both per topic.
* A topic whose message type is not installed (``/tf`` of the run files: tf2_msgs has no Python
  package here) is not played, with a warning; named in ``--topics`` it is an error.
* ``--topics`` plays only the named topics, ``--remap OLD:=NEW`` publishes OLD under NEW (names
  without a leading ``/`` are taken as absolute, as recorded).
* ``--clock [HZ]`` publishes the bag time on ``/clock`` at HZ (default 40) while playing; the
  recorded ``/clock`` topic is then not played (one time source).
* ``--loop`` plays the bag again and again until stopped.
* Before the first message: ``--wait-for-subscribers N`` (N default 1) waits until every played
  topic has at least N subscriber *nodes* matched (counted as nodes, not subscriptions: the
  project's nodes subscribe to the reference twice, :mod:`ilc_ros_common.graph`);
  ``--wait-for-nodes ilc_learner,run_recorder`` waits until each named node subscribes to a
  played topic and, on every played topic it subscribes to, the matched subscriber nodes are at
  least as many as the named ones there. The condition must hold for
  :data:`SETTLE_S` (a node's subscriptions are discovered one by one), at most
  ``--wait-timeout S`` (default 30 s); then the bag plays anyway, with a warning naming what is
  missing. A volatile topic (a reference from a bag without QoS, made volatile) reaches only
  the subscribers matched when it is published: wait for all of them.
* A recording of the older two-topic form (:mod:`ilc_ros_common.correction_msg`) plays in
  the current one: each recorded alpha goes out as an ``ilc_interfaces/msg/ModelCorrection``
  (stamped with its log time) with the identification of its iteration, which is not played on
  its own topic.
* At the end the command waits up to ``--wait-for-all-acked S`` (default 5 s; 0: do not
  wait) until every subscriber of a reliable topic acknowledged all messages, as ``ros2 bag
  play --wait-for-all-acked`` does: a reliable writer resends what a subscriber missed only
  while it exists, so a process that exits right after its last write can lose the last
  messages. Subscribers acknowledge when the writer asks: Fast DDS's default is every 3 s, and
  the command runs with the profile of :mod:`ilc_ros_common.dds_discovery` (every 0.1 s, unless
  a profiles file or another RMW is set), so the wait is short. A stop signal ends it.

Publishing runs in a thread of the node (:meth:`BagPlayer.play`); the messages are the recorded
CDR bytes, published without deserializing (but for the older form's corrections).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from ilc_ros_common.correction_msg import (
    LEGACY_IDENTIFIED_TOPIC,
    LEGACY_TYPE,
    MODEL_CORRECTION_TYPE,
    LegacyJoin,
    model_correction_to_msg,
)
from ilc_ros_common.dds_discovery import PROFILES_ENV, TRANSPORT_ENV, discovery_env
from ilc_ros_common.graph import matched_subscriber_nodes
from ilc_ros_common.node_main import RosSession, run_node
from ilc_ros_common.topics import CLOCK_TOPIC, CORRECTION_TOPIC
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from robot_path.stamps import from_ns, sec_nanosec, to_ns
from rosgraph_msgs.msg import Clock

from ilc_recording.bag_io import BagError, BagReader
from ilc_recording.bag_qos import QosFormatError, TopicQos, parse_qos_overrides, playback_qos
from ilc_recording.msg_definitions import MessageTypeError, message_class
from ilc_recording.recorder import DEFAULT_TOPICS
from ilc_recording.ros_cli import split_ros_args

DEFAULT_CLOCK_HZ = 40.0
#: How long the subscribers waited for must stay matched before playback starts, s.
SETTLE_S = 0.5
#: Longest single wait for acknowledgements, s (:meth:`BagPlayer.wait_for_acked`).
ACK_SLICE_S = 0.1
#: The project's topics (absolute names, as recorded) and the QoS their publishers offer.
PROJECT_QOS: dict[str, TopicQos] = {
    (t.name if t.name.startswith("/") else "/" + t.name): t.qos for t in DEFAULT_TOPICS}
RECORDED_CORRECTION = "/" + CORRECTION_TOPIC


def absolute_topic(name: str) -> str:
    """Recorded (absolute) form of a topic name given on the command line."""
    return name if name.startswith("/") else f"/{name}"


def parse_remap(rules: Iterable[str]) -> dict[str, str]:
    """``{old: new}`` of ``OLD:=NEW`` rules (old made absolute); raises ValueError."""
    out = {}
    for rule in rules:
        old, sep, new = rule.partition(":=")
        if not sep or not old or not new:
            raise ValueError(f"remap rule '{rule}' is not OLD:=NEW")
        out[absolute_topic(old)] = new
    return out


class BagPlayer(Node):
    """Publishes the messages of ``bag`` with their recorded timing (see module docstring).

    ``topics``: recorded topic names to play (default all); ``remap``: recorded name -> output
    name; ``clock_hz``: publish ``/clock`` at this rate (None: do not); ``rate``: speed factor
    (> 0); ``start_offset``: seconds of the bag to skip. Raises ValueError / BagError on bad
    input (unknown topics, non-positive rate, ...).
    """

    def __init__(self, bag: str | Path, *, rate: float = 1.0,
                 topics: Sequence[str] | None = None, remap: Mapping[str, str] | None = None,
                 loop: bool = False, clock_hz: float | None = None, start_offset: float = 0.0,
                 qos_overrides: Mapping[str, TopicQos] | None = None,
                 node_name: str = "bag_player", **node_kwargs) -> None:
        if not rate > 0.0:
            raise ValueError(f"playback rate {rate} must be positive")
        if clock_hz is not None and not clock_hz > 0.0:
            raise ValueError(f"clock rate {clock_hz} Hz must be positive")
        if not start_offset >= 0.0:
            raise ValueError(f"start offset {start_offset} s must be >= 0")
        self.reader = BagReader(bag)
        try:
            selected = (list(self.reader.topics) if topics is None
                        else [absolute_topic(t) for t in topics])
            missing = [t for t in selected if t not in self.reader.topics]
            if missing:
                raise BagError(f"topics {missing} are not in {bag} "
                               f"(it has {sorted(self.reader.topics)})")
            remap = {absolute_topic(k): v for k, v in (remap or {}).items()}
            unknown = [k for k in remap if k not in self.reader.topics]
            if unknown:
                raise BagError(f"remapped topics {unknown} are not in {bag} "
                               f"(it has {sorted(self.reader.topics)})")
            if clock_hz is not None and CLOCK_TOPIC in selected:
                selected.remove(CLOCK_TOPIC)
            # the older form: its identification is joined into the correction it belongs to
            legacy = (RECORDED_CORRECTION in selected
                      and self.reader.topics[RECORDED_CORRECTION].type_name == LEGACY_TYPE)
            if legacy and LEGACY_IDENTIFIED_TOPIC in selected:
                selected.remove(LEGACY_IDENTIFIED_TOPIC)
            # Fail before creating the node if a named topic's type is not installed; of a
            # whole bag, such topics (e.g. /tf: tf2_msgs has no Python package) are not played.
            not_installed = []
            for t in list(selected):
                try:
                    message_class(self.reader.topics[t].type_name)
                except MessageTypeError:
                    if topics is not None:
                        raise
                    selected.remove(t)
                    not_installed.append(f"{t} ({self.reader.topics[t].type_name})")
            super().__init__(node_name, **node_kwargs)
        except BaseException:
            self.reader.close()
            raise
        self.rate = float(rate)
        self.loop = bool(loop)
        self.clock_hz = clock_hz
        self.start_offset_ns = int(to_ns(start_offset))
        self.topics = selected
        self._legacy = legacy
        self._read = selected + ([LEGACY_IDENTIFIED_TOPIC] if legacy and LEGACY_IDENTIFIED_TOPIC
                                 in self.reader.topics else [])
        self.output_names = {t: remap.get(t, t) for t in selected}
        self.published: dict[str, int] = dict.fromkeys(selected, 0)
        self.publishers_by_topic = {}
        self.offered_qos: dict[str, TopicQos] = {}
        overrides = dict(qos_overrides or {})
        for t in selected:
            info = self.reader.topics[t]
            offered = overrides.get(t) or (playback_qos(info.qos) if info.qos
                                           else PROJECT_QOS.get(t, TopicQos()))
            self.offered_qos[t] = offered
            qos = offered.to_profile()
            type_name = (MODEL_CORRECTION_TYPE if legacy and t == RECORDED_CORRECTION
                         else info.type_name)
            self.publishers_by_topic[t] = self.create_publisher(
                message_class(type_name), self.output_names[t], qos)
        self._clock_pub = (self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
                           if clock_hz is not None else None)
        self._stop = threading.Event()
        self._done = threading.Event()
        self._ready_since: float | None = None
        self._graph_seen: set[tuple[str, str]] = set()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        if not_installed:
            self.get_logger().warn(f"not played, their message types are not installed: "
                                   f"{', '.join(not_installed)}")
        if clock_hz is not None and CLOCK_TOPIC in self.reader.topics:
            self.get_logger().info("publishing /clock; the recorded /clock is not played")

    def missing_subscribers(self, count: int = 1, nodes: Sequence[str] = (),
                            topics: Iterable[str] | None = None) -> list[str]:
        """What playback still waits for (empty: nothing): played ``topics`` (recorded names,
        default all) with fewer than ``count`` subscriber nodes surely matched, or fewer than
        the named ``nodes`` that subscribe to them; named nodes on no played topic."""
        missing, seen = [], set()
        self._graph_seen = set()
        for t in (self.topics if topics is None else [absolute_topic(t) for t in topics]):
            pub = self.publishers_by_topic[t]
            subscriptions = self.get_subscriptions_info_by_topic(pub.topic_name)
            present = {info.node_name for info in subscriptions}
            self._graph_seen |= {(t, n) for n in present}
            named = [n for n in nodes if n in present]
            seen.update(named)
            need = max(count, len(named))
            have = matched_subscriber_nodes(pub, subscriptions)
            if have < need:
                missing.append(f"{pub.topic_name} ({have} of {need} subscriber nodes)")
        return missing + [f"node {n}" for n in nodes if n not in seen]

    def subscribers_ready(self, count: int = 1, nodes: Sequence[str] = (),
                          topics: Iterable[str] | None = None) -> bool:
        """True once :meth:`missing_subscribers` has been empty, and the subscriber nodes of the
        played topics unchanged, for :data:`SETTLE_S` (call it repeatedly while the graph
        updates: a node's subscriptions are discovered one by one)."""
        now = time.monotonic()
        before = self._graph_seen
        if self.missing_subscribers(count, nodes, topics) or self._graph_seen != before:
            self._ready_since = None
            return False
        if self._ready_since is None:
            self._ready_since = now
        return now - self._ready_since >= SETTLE_S

    def wait_for_subscribers(self, timeout: float, topics: Iterable[str] | None = None,
                             count: int = 1, nodes: Sequence[str] = ()) -> bool:
        """Wait until :meth:`subscribers_ready`; False on timeout or stop (the node must be
        spun by another thread for its graph to update)."""
        deadline = time.monotonic() + timeout
        while not self.subscribers_ready(count, nodes, topics):
            if time.monotonic() >= deadline or self._stop.wait(0.01):
                return False
        return True

    def wait_for_acked(self, timeout: float, stop: Callable[[], bool] | None = None
                       ) -> list[str]:
        """Wait up to ``timeout`` s until the subscribers of each reliable topic acknowledged
        every message published on it, in slices of at most :data:`ACK_SLICE_S` (``stop()``
        true ends the wait early: a signal is handled between them); returns the (output)
        topics still unacknowledged."""
        deadline = time.monotonic() + max(0.0, timeout)
        late = list(self.publishers_by_topic)
        while True:
            for topic in list(late):
                left = min(ACK_SLICE_S, max(0.0, deadline - time.monotonic()))
                if self.publishers_by_topic[topic].wait_for_all_acked(
                        Duration(nanoseconds=int(to_ns(left)))):
                    late.remove(topic)
            if not late or time.monotonic() >= deadline or (stop is not None and stop()):
                return [self.output_names[t] for t in late]

    def play(self) -> None:
        """Start playback in a thread (returns at once; see :meth:`wait`)."""
        if self._thread is not None:
            raise RuntimeError("playback already started")
        self._thread = threading.Thread(target=self._run, name="bag_player", daemon=True)
        self._thread.start()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until playback ended (True) or ``timeout`` s passed (False)."""
        return self._done.wait(timeout)

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def stop(self) -> None:
        """Stop playback and join the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._play_once()
                if not self.loop:
                    break
        except BaseException as exc:  # reported by main / the caller via .error
            self.error = exc
            self.get_logger().error(f"playback failed: {exc}")
        finally:
            self._done.set()

    def _play_once(self) -> None:
        if self.reader.start_time_ns is None:
            return
        bag0 = self.reader.start_time_ns + self.start_offset_ns
        wall0 = time.monotonic_ns()
        period_ns = int(1e9 / self.clock_hz) if self.clock_hz else 0
        self._next_clock_ns = wall0
        join = LegacyJoin() if self._legacy else None
        for raw in self.reader.raw_messages(self._read, start_time_ns=bag0):
            data = raw.data
            if join is not None and raw.topic in (RECORDED_CORRECTION, LEGACY_IDENTIFIED_TOPIC):
                data = self._legacy_step(join, raw.topic, raw.data, raw.log_time_ns)
                if data is None:  # an identification: goes out with its correction
                    continue
            due = wall0 + int((raw.log_time_ns - bag0) / self.rate)
            if not self._sleep_until(due, bag0, wall0, period_ns):
                return
            self.publishers_by_topic[raw.topic].publish(data)
            self.published[raw.topic] += 1

    def _legacy_step(self, join: LegacyJoin, topic: str, data: bytes, log_time_ns: int):
        """The ModelCorrection message an older-form message completes, or None."""
        try:
            step = join.take(topic, deserialize_message(data, message_class(LEGACY_TYPE)))
        except ValueError as exc:  # CorrectionError, ParametricError
            raise BagError(f"{self.reader.path}: the message on '{topic}' at {log_time_ns} ns "
                           f"is not a valid learning step: {exc}") from None
        return None if step is None else model_correction_to_msg(step,
                                                                 float(from_ns(log_time_ns)))

    def _publish_clock(self, now_ns: int, bag0: int, wall0: int) -> None:
        bag_now = bag0 + int((now_ns - wall0) * self.rate)
        msg = Clock()
        sec, nanosec = sec_nanosec(bag_now)
        msg.clock.sec, msg.clock.nanosec = int(sec), int(nanosec)
        self._clock_pub.publish(msg)

    def _sleep_until(self, due_ns: int, bag0: int, wall0: int, period_ns: int) -> bool:
        """Sleep until ``due_ns`` (monotonic), publishing /clock ticks on the way; False if
        stopped."""
        while True:
            now = time.monotonic_ns()
            wake = due_ns
            if self._clock_pub is not None:
                if self._next_clock_ns <= now:
                    self._publish_clock(now, bag0, wall0)
                    self._next_clock_ns = max(self._next_clock_ns + period_ns, now)
                    continue
                wake = min(wake, self._next_clock_ns)
            if wake <= now:
                return not self._stop.is_set()
            if self._stop.wait((wake - now) / 1e9):
                return False

    def destroy_node(self) -> None:
        self.stop()
        self.reader.close()
        super().destroy_node()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ilc-replay", description=__doc__.splitlines()[0])
    p.add_argument("bag", help="MCAP file, rosbag2 directory or .db3 file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (> 0)")
    p.add_argument("--topics", nargs="+", default=None, metavar="T", help="topics to play")
    p.add_argument("--remap", nargs="+", default=[], metavar="OLD:=NEW",
                   help="publish recorded topic OLD as NEW")
    p.add_argument("--loop", action="store_true", help="play again and again until stopped")
    p.add_argument("--clock", type=float, nargs="?", const=DEFAULT_CLOCK_HZ, default=None,
                   metavar="HZ", help=f"publish /clock at HZ (default {DEFAULT_CLOCK_HZ:g})")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="skip the first S seconds of the bag")
    p.add_argument("--delay", type=float, default=0.0, metavar="S",
                   help="wait S seconds before playing (discovery)")
    p.add_argument("--wait-for-subscribers", type=int, nargs="?", const=1, default=None,
                   metavar="N", help="before the first message, wait until every played topic "
                   "has N (default 1) subscriber nodes matched (nodes, not subscriptions)")
    p.add_argument("--wait-for-nodes", default="", metavar="NAMES",
                   help="comma-separated node names (e.g. ilc_learner,run_recorder): before the "
                        "first message, wait until each is matched on the topics it subscribes "
                        "to")
    p.add_argument("--wait-timeout", type=float, default=30.0, metavar="S",
                   help="longest wait for --wait-for-subscribers/--wait-for-nodes, s "
                        "(default 30); then play anyway, with a warning")
    p.add_argument("--wait-for-all-acked", type=float, default=5.0, metavar="S",
                   help="at the end, wait up to S s (default 5; 0: do not) until the "
                        "subscribers of reliable topics acknowledged every message")
    p.add_argument("--qos-profile-overrides-path", type=Path, default=None, metavar="FILE",
                   help="YAML of topic -> QoS policies, as for ros2 bag play")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ilc-replay``; returns the exit status (2 on a bad bag or argument, one
    line on stderr)."""
    argv = list(sys.argv if argv is None else ["ilc-replay", *argv])
    own, ros_args = split_ros_args(argv)
    args = _parser().parse_args(own)
    try:
        remap = parse_remap(args.remap)
    except ValueError as exc:
        print(f"ilc-replay: {exc}", file=sys.stderr)
        return 2
    nodes = [n.strip() for n in args.wait_for_nodes.split(",") if n.strip()]
    count = 0 if args.wait_for_subscribers is None else args.wait_for_subscribers
    if args.wait_for_subscribers is not None and count < 1:
        print(f"ilc-replay: --wait-for-subscribers {count} must be >= 1 (subscriber nodes per "
              "topic)", file=sys.stderr)
        return 2
    if not args.wait_timeout > 0.0:
        print(f"ilc-replay: --wait-timeout {args.wait_timeout:g} must be > 0 s", file=sys.stderr)
        return 2
    if not args.wait_for_all_acked >= 0.0:
        print(f"ilc-replay: --wait-for-all-acked {args.wait_for_all_acked:g} must be >= 0 s",
              file=sys.stderr)
        return 2
    overrides = None
    if args.qos_profile_overrides_path is not None:
        path = args.qos_profile_overrides_path
        try:
            overrides = parse_qos_overrides(path.read_text(), str(path))
        except (OSError, QosFormatError) as exc:
            print(f"ilc-replay: --qos-profile-overrides-path: {exc}", file=sys.stderr)
            return 2

    def play(node: BagPlayer, session: RosSession) -> int:
        session.spin_for(args.delay)  # discovery
        if (count or nodes) and not session.stopped:
            ready = session.spin_until(lambda: node.subscribers_ready(count, nodes),
                                       args.wait_timeout)
            missing = node.missing_subscribers(count, nodes)
            if not ready and missing and not session.stopped:
                node.get_logger().warn(f"playing without {', '.join(missing)}: not matched "
                                       f"within {args.wait_timeout:g} s (--wait-timeout)")
        if session.stopped:
            return 0
        node.play()
        session.spin_until(lambda: node.done)
        if node.error is not None:
            return 1
        if not session.stopped and args.wait_for_all_acked > 0.0:
            late = node.wait_for_acked(args.wait_for_all_acked, lambda: session.stopped)
            if late and not session.stopped:  # a signal ends the wait: no warning then
                node.get_logger().warn(f"topics {late}: not every message was acknowledged "
                                       f"within {args.wait_for_all_acked:g} s "
                                       "(--wait-for-all-acked); a subscriber may miss the last")
        return 0

    # Heartbeats every 0.1 s instead of 3 s (ilc_ros_common.dds_discovery): the subscribers
    # acknowledge the last messages at once, and the end's wait is short.
    saved = {k: os.environ.get(k) for k in (PROFILES_ENV, TRANSPORT_ENV)}
    with tempfile.TemporaryDirectory(prefix="ilc-replay-") as profile_dir:
        discovery_env(os.environ, Path(profile_dir))
        try:
            return run_node(lambda: BagPlayer(args.bag, rate=args.rate, topics=args.topics,
                                              remap=remap, loop=args.loop, clock_hz=args.clock,
                                              start_offset=args.start_offset,
                                              qos_overrides=overrides),
                            ros_args, prog="ilc-replay", body=play)
        finally:  # main may run in a caller's process
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
