"""ROS 2 MCAP bags: writing one file per run and reading MCAP files or rosbag2 directories.

Written files follow the MCAP ``ros2`` profile as the rosbag2 MCAP storage plugin writes it:

* header profile ``ros2``; one schema per type, named ``pkg/msg/Type``, encoding ``ros2msg``,
  data = the full definition with all dependent definitions (:mod:`msg_definitions`; for a
  type without an installed package, as tf2_msgs, the ``rosbags`` type store's);
* one channel per topic (fully qualified name), message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (rosbag2 YAML, :mod:`bag_qos`) and ``topic_type_hash`` (RIHS01);
* messages are the CDR bytes rclpy serializes (``serialize_message``, or the bytes of a raw
  subscription), log time = receive time (ns), sequence numbers per channel;
* one metadata record (default name ``ilc_run``) with string values, e.g. scenario, iteration,
  revision (:func:`run_metadata`); zstd-compressed chunks, summary with Statistics (rosbag2's
  reader needs it).

No metadata record named ``rosbag2`` is written: rosbag2 would then parse its
``serialized_metadata`` and, without it, read the QoS strings as bag format 8 (integers).

A :class:`BagWriter` writes ``<name>.mcap.part`` and renames it to ``<name>.mcap`` in
:meth:`BagWriter.finish`, after the footer is written and the file synced: a ``.mcap`` file is
always complete, and killing the process (SIGKILL) loses only the ``.part`` file in progress.

:class:`BagReader` reads an MCAP file with the ``mcap`` library, and a rosbag2 directory
(``metadata.yaml`` + ``.mcap`` or ``.db3`` files) or a ``.db3`` file with ``rosbags``; it yields
messages in log-time order as raw CDR bytes or deserialized with rclpy.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rclpy.serialization import deserialize_message, serialize_message

from ilc_recording.bag_qos import (
    TopicQos,
    dump_offered_qos,
    duration_ns,
    parse_offered_qos,
)
from ilc_recording.msg_definitions import (
    MessageTypeError,
    full_definition,
    message_class,
    normalize_type_name,
    type_hash,
    type_name_of,
)
from ilc_recording.tf_messages import schema_text, store_has
from ilc_recording.tf_messages import type_hash as store_type_hash

RUN_METADATA_NAME = "ilc_run"
PART_SUFFIX = ".part"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


class BagError(ValueError):
    """A bag that cannot be written or read as asked (message names the file and topic)."""


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: name, ``pkg/msg/Type``, offered QoS profiles, RIHS01 hash, count."""

    name: str
    type_name: str
    qos: tuple[TopicQos, ...] = ()
    type_hash: str | None = None
    message_count: int | None = None


@dataclass(frozen=True)
class RawMessage:
    """One recorded message as CDR bytes; times in ns."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass(frozen=True)
class BagMessage:
    """One recorded message deserialized to its rclpy message class; log time in ns."""

    topic: str
    type_name: str
    message: Any
    log_time_ns: int


@dataclass(frozen=True)
class MetadataRecord:
    """An MCAP metadata record (or a rosbag2 directory's ``custom_data``)."""

    name: str
    data: dict[str, str]


def run_metadata(scenario: str, iteration: int, revision: str,
                 **extra: object) -> dict[str, str]:
    """Values of the ``ilc_run`` metadata record (all strings, as MCAP requires)."""
    out = {"scenario": str(scenario), "iteration": str(int(iteration)),
           "revision": str(revision)}
    out.update({str(k): str(v) for k, v in extra.items()})
    return out


def schema_of(type_name: str) -> tuple[str, str | None]:
    """Full ``ros2msg`` definition and RIHS01 hash of ``pkg/msg/Type``: from the installed
    definitions, else (a package without a Python wheel here, as tf2_msgs) from the ``rosbags``
    type store (:mod:`ilc_recording.tf_messages`); MessageTypeError if neither has it."""
    try:
        return full_definition(type_name), type_hash(type_name)
    except MessageTypeError:
        if not store_has(type_name):
            raise
        return schema_text(type_name), store_type_hash(type_name)


def partial_path(path: Path) -> Path:
    """Path a writer uses for ``path`` until it is finished."""
    return path.with_name(path.name + PART_SUFFIX)


class BagWriter:
    """One ROS 2 MCAP file (see module docstring); use as a context manager or call finish().

    ``path`` is the final ``.mcap`` path; it must not exist yet. ``metadata`` are the values of
    the metadata record ``metadata_name`` written at finish (update :attr:`metadata` until
    then). ``compression`` is ``zstd``, ``lz4`` or ``none``.
    """

    def __init__(self, path: str | os.PathLike, *, metadata: Mapping[str, str] | None = None,
                 metadata_name: str = RUN_METADATA_NAME, compression: str = "zstd",
                 chunk_size: int = 1 << 20) -> None:
        self.path = Path(path)
        if self.path.suffix != ".mcap":
            raise BagError(f"bag path {self.path} must end in .mcap")
        if self.path.exists():
            raise BagError(f"bag {self.path} exists already; not overwriting a recording")
        if compression not in _COMPRESSION:
            raise BagError(f"compression '{compression}' is not one of {sorted(_COMPRESSION)}")
        self.metadata: dict[str, str] = dict(metadata or {})
        self.metadata_name = metadata_name
        self._part = partial_path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self._part, "wb")
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=_COMPRESSION[compression])
        self._writer.start(profile="ros2", library=f"ilc_recording.bag_io mcap-{version('mcap')}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence: dict[str, int] = {}
        self.message_count = 0
        self.start_time_ns: int | None = None
        self.end_time_ns: int | None = None
        self._finished = False

    @property
    def topics(self) -> dict[str, str]:
        """Added topics and their ``pkg/msg/Type``."""
        return {t: type_name for t, (_, type_name) in self._channels.items()}

    def add_topic(self, topic: str, type_name: str,
                  qos: TopicQos | Sequence[TopicQos] = ()) -> None:
        """Register ``topic`` of ``type_name`` with its offered QoS profile(s); registering the
        same topic again with the same type is a no-op, with another type an error."""
        self._check_open()
        type_name = normalize_type_name(type_name)
        if topic in self._channels:
            known = self._channels[topic][1]
            if known != type_name:
                raise BagError(f"topic '{topic}' is '{known}' in {self.path}, not '{type_name}'")
            return
        definition, digest = schema_of(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=definition.encode())
        profiles = [qos] if isinstance(qos, TopicQos) else list(qos)
        meta = {"offered_qos_profiles": dump_offered_qos(profiles)}
        if digest:
            meta["topic_type_hash"] = digest
        cid = self._writer.register_channel(topic=topic, message_encoding="cdr",
                                            schema_id=self._schemas[type_name], metadata=meta)
        self._channels[topic] = (cid, type_name)
        self._sequence[topic] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append the CDR bytes of one message on an added topic."""
        self._check_open()
        try:
            cid, _ = self._channels[topic]
        except KeyError:
            raise BagError(f"topic '{topic}' was not added to {self.path}") from None
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise BagError(f"negative log time {log_time_ns} ns on '{topic}' in {self.path}")
        self._writer.add_message(
            channel_id=cid, log_time=log_time_ns, data=bytes(data),
            publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns),
            sequence=self._sequence[topic])
        self._sequence[topic] += 1
        self.message_count += 1
        if self.start_time_ns is None or log_time_ns < self.start_time_ns:
            self.start_time_ns = log_time_ns
        if self.end_time_ns is None or log_time_ns > self.end_time_ns:
            self.end_time_ns = log_time_ns

    def write_message(self, topic: str, msg: Any, log_time_ns: int,
                      qos: TopicQos | Sequence[TopicQos] = ()) -> None:
        """Serialize ``msg`` with rclpy and append it; adds the topic (with ``qos``) if new."""
        if topic not in self._channels:
            self.add_topic(topic, type_name_of(type(msg)), qos)
        self.write(topic, serialize_message(msg), log_time_ns)

    def finish(self) -> Path:
        """Write the metadata record and summary, sync, rename to :attr:`path`; idempotent."""
        if self._finished:
            return self.path
        self._finished = True
        try:
            if self.metadata:
                self._writer.add_metadata(self.metadata_name, dict(self.metadata))
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()
        os.replace(self._part, self.path)
        return self.path

    def _check_open(self) -> None:
        if self._finished:
            raise BagError(f"bag {self.path} is finished")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.finish()


def _qos_of_rosbags(profiles: Iterable[Any]) -> tuple[TopicQos, ...]:
    out = []
    for q in profiles:
        out.append(TopicQos(
            history=q.history.name.lower(), depth=int(q.depth),
            reliability=q.reliability.name.lower(), durability=q.durability.name.lower(),
            deadline_ns=duration_ns(q.deadline.sec, q.deadline.nsec),
            lifespan_ns=duration_ns(q.lifespan.sec, q.lifespan.nsec),
            liveliness=q.liveliness.name.lower(),
            liveliness_lease_duration_ns=duration_ns(q.liveliness_lease_duration.sec,
                                                     q.liveliness_lease_duration.nsec),
            avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions)))
    return tuple(out)


class BagReader:
    """Reader of an MCAP file, a ``.db3`` file or a rosbag2 directory (see module docstring).

    :attr:`topics` maps topic names to :class:`TopicInfo`, :attr:`metadata` lists the metadata
    records; :attr:`start_time_ns`/:attr:`end_time_ns` bound the log times (None if empty).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {self.path} does not exist")
        self._stream = None
        self._rosbags = None
        self.metadata: list[MetadataRecord] = []
        try:
            if self.path.is_file() and self.path.suffix == ".mcap":
                self._open_mcap()
            elif self.path.is_dir() or self.path.suffix == ".db3":
                self._open_rosbags()
            else:
                raise BagError(f"{self.path} is neither an .mcap/.db3 file nor a rosbag2 "
                               "directory")
        except BaseException:
            self.close()
            raise

    def _open_mcap(self) -> None:
        self._stream = open(self.path, "rb")
        try:
            self._mcap = make_reader(self._stream)
            summary = self._mcap.get_summary()
        except Exception as exc:  # mcap raises several error types for truncated files
            raise BagError(f"{self.path} is not a complete MCAP file ({exc})") from None
        if summary is None:
            raise BagError(f"{self.path} has no MCAP summary (unfinished recording?)")
        stats = summary.statistics
        counts = stats.channel_message_counts if stats is not None else None
        self.topics: dict[str, TopicInfo] = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            if schema is None:
                raise BagError(f"channel '{ch.topic}' in {self.path} has no schema")
            if ch.message_encoding != "cdr":
                raise BagError(f"channel '{ch.topic}' in {self.path} is encoded "
                               f"'{ch.message_encoding}', not cdr")
            try:
                qos = tuple(parse_offered_qos(ch.metadata.get("offered_qos_profiles")))
            except ValueError as exc:
                raise BagError(f"topic '{ch.topic}' in {self.path}: {exc}") from None
            self.topics[ch.topic] = TopicInfo(
                ch.topic, normalize_type_name(schema.name), qos,
                ch.metadata.get("topic_type_hash") or None,
                None if counts is None else counts.get(cid, 0))
        has = stats is not None and stats.message_count > 0
        self.start_time_ns = stats.message_start_time if has else None
        self.end_time_ns = stats.message_end_time if has else None
        self.message_count = stats.message_count if stats is not None else None
        self.metadata = [MetadataRecord(m.name, dict(m.metadata))
                         for m in self._mcap.iter_metadata()]

    def _open_rosbags(self) -> None:
        from rosbags.rosbag2 import Reader

        try:
            self._rosbags = Reader(self.path)
            self._rosbags.open()
        except Exception as exc:
            self._rosbags = None
            raise BagError(f"rosbags cannot open {self.path}: {exc}") from None
        reader = self._rosbags
        self.topics = {}
        for conn in reader.connections:
            info = TopicInfo(conn.topic, normalize_type_name(conn.msgtype),
                             _qos_of_rosbags(conn.ext.offered_qos_profiles),
                             conn.digest or None, conn.msgcount)
            if conn.topic in self.topics and self.topics[conn.topic].type_name != info.type_name:
                raise BagError(f"topic '{conn.topic}' has two types in {self.path}")
            self.topics.setdefault(conn.topic, info)
        self.message_count = reader.message_count
        self.start_time_ns = reader.start_time if reader.message_count else None
        self.end_time_ns = reader.end_time - 1 if reader.message_count else None
        if self.path.is_dir():
            for mcap_file in sorted(self.path.glob("*.mcap")):
                with open(mcap_file, "rb") as f:
                    self.metadata += [MetadataRecord(m.name, dict(m.metadata))
                                      for m in make_reader(f).iter_metadata()]
            custom = reader.storage.metadata.custom
            if custom:
                self.metadata.append(MetadataRecord("custom_data", dict(custom)))

    def _select(self, topics: Iterable[str] | None) -> list[str]:
        if topics is None:
            return list(self.topics)
        wanted = list(topics)
        missing = [t for t in wanted if t not in self.topics]
        if missing:
            raise BagError(f"topics {missing} are not in {self.path} "
                           f"(it has {sorted(self.topics)})")
        return wanted

    def raw_messages(self, topics: Iterable[str] | None = None,
                     start_time_ns: int | None = None) -> Iterator[RawMessage]:
        """Messages (CDR bytes) of ``topics`` (default all) in log-time order, from
        ``start_time_ns`` on."""
        selected = self._select(topics)
        if self._rosbags is not None:
            conns = [c for c in self._rosbags.connections if c.topic in selected]
            if not conns:
                return
            for conn, t, data in self._rosbags.messages(conns, start=start_time_ns):
                yield RawMessage(conn.topic, self.topics[conn.topic].type_name, bytes(data),
                                 t, t)
            return
        if not selected:
            return
        for _, ch, m in self._mcap.iter_messages(topics=selected, starting_at=start_time_ns,
                                                 log_time_order=True):
            yield RawMessage(ch.topic, self.topics[ch.topic].type_name, bytes(m.data),
                             m.log_time, m.publish_time)

    def messages(self, topics: Iterable[str] | None = None,
                 start_time_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages deserialized with rclpy into their installed message classes."""
        for raw in self.raw_messages(topics, start_time_ns):
            cls = message_class(raw.type_name)
            try:
                msg = deserialize_message(raw.data, cls)
            except Exception as exc:
                raise BagError(f"message on '{raw.topic}' at {raw.log_time_ns} ns in "
                               f"{self.path} does not deserialize as {raw.type_name}: "
                               f"{exc}") from None
            yield BagMessage(raw.topic, raw.type_name, msg, raw.log_time_ns)

    def metadata_record(self, name: str = RUN_METADATA_NAME) -> dict[str, str] | None:
        """Values of the last metadata record called ``name``, None if there is none."""
        found = [m.data for m in self.metadata if m.name == name]
        return found[-1] if found else None

    def close(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._stream = None
        if self._rosbags is not None:
            self._rosbags.close()
            self._rosbags = None

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def read_messages(path: str | os.PathLike,
                  topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Deserialized messages of a bag in log-time order (opens and closes the bag)."""
    with BagReader(path) as reader:
        yield from reader.messages(topics)


def read_metadata(path: str | os.PathLike) -> list[MetadataRecord]:
    """Metadata records of a bag."""
    with BagReader(path) as reader:
        return list(reader.metadata)


def complete_runs(bag_dir: str | os.PathLike) -> dict[int, list[str]]:
    """Iteration -> names of the files in ``bag_dir`` holding it as a complete run (``ilc_run``
    metadata ``complete: true``), in name order; a repeated run can have several."""
    out: dict[int, list[str]] = {}
    for path in sorted(Path(bag_dir).glob("*.mcap")):
        with BagReader(path) as bag:
            meta = bag.metadata_record() or {}
        if meta.get("complete") == "true":
            out.setdefault(int(meta["iteration"]), []).append(path.name)
    return out
