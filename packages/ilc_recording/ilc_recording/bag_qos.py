"""QoS profiles as rosbag2 stores them (``offered_qos_profiles``) and as rclpy uses them.

rosbag2 (Jazzy, bag format version 9) writes ``offered_qos_profiles`` as a YAML list, one entry
per publisher that offered the topic, with the policies as rmw short names::

    - history: keep_last
      depth: 1
      reliability: reliable
      durability: transient_local
      deadline: {sec: 9223372036, nsec: 854775807}
      lifespan: {sec: 9223372036, nsec: 854775807}
      liveliness: automatic
      liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
      avoid_ros_namespace_conventions: false

Durations are seconds + nanoseconds; ``sec: 9223372036, nsec: 854775807`` (2**63 - 1 ns) is
infinite, ``0, 0`` the rmw default. Older bags (format <= 8) store the policies as integers (the
rmw enum values); :func:`parse_offered_qos` reads both.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import yaml
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from robot_path.stamps import NS_PER_S, ns_from_sec_nanosec, sec_nanosec

INFINITE_NS = 2**63 - 1
DEFAULT_PLAYBACK_DEPTH = 10
_POLICIES = {
    "history": HistoryPolicy,
    "reliability": ReliabilityPolicy,
    "durability": DurabilityPolicy,
    "liveliness": LivelinessPolicy,
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


class QosFormatError(ValueError):
    """An ``offered_qos_profiles`` string that is not a rosbag2 QoS list."""


@dataclass(frozen=True, kw_only=True)
class TopicQos:
    """One QoS profile; policies are rmw short names, durations in ns (0 = rmw default)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = "system_default"
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for field, enum in _POLICIES.items():
            value = getattr(self, field)
            if value != "unknown" and value not in enum.short_keys():
                raise QosFormatError(f"QoS {field} '{value}' is not one of "
                                     f"{[*enum.short_keys(), 'unknown']}")
        if self.depth < 0:
            raise QosFormatError(f"QoS depth {self.depth} is negative")

    def to_dict(self) -> dict:
        """rosbag2 YAML entry of this profile."""
        out: dict = {"history": self.history, "depth": int(self.depth),
                     "reliability": self.reliability, "durability": self.durability}
        out["deadline"] = _duration_dict(self.deadline_ns)
        out["lifespan"] = _duration_dict(self.lifespan_ns)
        out["liveliness"] = self.liveliness
        out["liveliness_lease_duration"] = _duration_dict(self.liveliness_lease_duration_ns)
        out["avoid_ros_namespace_conventions"] = bool(self.avoid_ros_namespace_conventions)
        return out

    def to_profile(self) -> QoSProfile:
        """rclpy QoSProfile; an unknown or system-default history (what the ROS graph reports
        for remote publishers) becomes keep-last with ``depth`` (10 when depth is 0), as
        ``ros2 bag play`` does."""
        history, depth = self.history, self.depth
        if history in ("unknown", "system_default"):
            history, depth = "keep_last", depth or DEFAULT_PLAYBACK_DEPTH
        if history == "keep_last" and depth == 0:
            depth = DEFAULT_PLAYBACK_DEPTH
        return QoSProfile(
            history=HistoryPolicy.get_from_short_key(history),
            depth=depth,
            reliability=_policy(ReliabilityPolicy, self.reliability),
            durability=_policy(DurabilityPolicy, self.durability),
            deadline=_duration(self.deadline_ns),
            lifespan=_duration(self.lifespan_ns),
            liveliness=_policy(LivelinessPolicy, self.liveliness),
            liveliness_lease_duration=_duration(self.liveliness_lease_duration_ns),
            avoid_ros_namespace_conventions=self.avoid_ros_namespace_conventions,
        )


def _policy(enum, key: str):
    return enum.SYSTEM_DEFAULT if key == "unknown" else enum.get_from_short_key(key)


def _duration(ns: int) -> Duration:
    return Duration(nanoseconds=min(int(ns), INFINITE_NS))


def _duration_dict(ns: int) -> dict:
    sec, nsec = sec_nanosec(min(int(ns), INFINITE_NS))
    return {"sec": int(sec), "nsec": int(nsec)}


def duration_ns(sec: int, nsec: int) -> int:
    """Whole nanoseconds of a QoS duration ``(sec, nsec)``, at most :data:`INFINITE_NS`."""
    if int(sec) > INFINITE_NS // NS_PER_S:  # beyond int64 nanoseconds: infinite
        return INFINITE_NS
    return min(int(ns_from_sec_nanosec(int(sec), int(nsec))), INFINITE_NS)


def _short_key(value) -> str:
    try:
        return value.short_key
    except AttributeError:
        return "unknown"


def qos_from_profile(profile: QoSProfile) -> TopicQos:
    """TopicQos of an rclpy QoSProfile (e.g. ``TopicEndpointInfo.qos_profile``)."""
    return TopicQos(
        history=_short_key(profile.history),
        depth=int(profile.depth),
        reliability=_short_key(profile.reliability),
        durability=_short_key(profile.durability),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=_short_key(profile.liveliness),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def dump_offered_qos(profiles: Iterable[TopicQos]) -> str:
    """rosbag2 ``offered_qos_profiles`` YAML string (empty string for no profiles).

    Memoized: a recorder opens a file per run with the same few profiles on every topic. A run
    file of 6 topics with 2 profiles each took 11.0 ms to open, 10 of them in the YAML emitter;
    0.99 ms memoized."""
    return _dump_offered_qos(tuple(profiles))


@functools.lru_cache(maxsize=256)
def _dump_offered_qos(profiles: tuple[TopicQos, ...]) -> str:
    """:func:`dump_offered_qos` of a tuple (hashable: ``TopicQos`` is frozen)."""
    if not profiles:
        return ""
    items = [p.to_dict() for p in profiles]
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False).strip()


def _policy_key(field: str, value) -> str:
    enum = _POLICIES[field]
    if isinstance(value, bool) or not isinstance(value, int | str):
        raise QosFormatError(f"QoS {field} {value!r} is neither a name nor an integer")
    if isinstance(value, int):
        try:
            return enum(value).short_key
        except (ValueError, AttributeError):
            return "unknown"
    key = value.strip().lower()
    return key if key in enum.short_keys() else "unknown"


def _duration_ns(field: str, value) -> int:
    if not isinstance(value, dict) or "sec" not in value or "nsec" not in value:
        raise QosFormatError(f"QoS {field} {value!r} is not a mapping with sec and nsec")
    return duration_ns(value["sec"], value["nsec"])


def parse_offered_qos(text: str | Sequence[dict] | None) -> list[TopicQos]:
    """Profiles of an ``offered_qos_profiles`` string (or already-parsed list); names and the
    integer encoding of bag format <= 8 both accepted. Raises QosFormatError naming the entry."""
    if text is None or (isinstance(text, str) and not text.strip()):
        return []
    try:
        items = yaml.safe_load(text) if isinstance(text, str) else list(text)
    except yaml.YAMLError as exc:
        raise QosFormatError(f"offered_qos_profiles is not YAML: {exc}") from None
    if items is None:
        return []
    if not isinstance(items, list):
        raise QosFormatError(f"offered_qos_profiles is a {type(items).__name__}, not a list")
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise QosFormatError(f"offered_qos_profiles entry {i} is not a mapping: {item!r}")
        try:
            out.append(TopicQos(
                history=_policy_key("history", item["history"]),
                depth=int(item["depth"]),
                reliability=_policy_key("reliability", item["reliability"]),
                durability=_policy_key("durability", item["durability"]),
                deadline_ns=_duration_ns("deadline", item["deadline"]),
                lifespan_ns=_duration_ns("lifespan", item["lifespan"]),
                liveliness=_policy_key("liveliness", item["liveliness"]),
                liveliness_lease_duration_ns=_duration_ns(
                    "liveliness_lease_duration", item["liveliness_lease_duration"]),
                avoid_ros_namespace_conventions=bool(item["avoid_ros_namespace_conventions"]),
            ))
        except KeyError as exc:
            raise QosFormatError(f"offered_qos_profiles entry {i} lacks {exc}") from None
        except QosFormatError as exc:
            raise QosFormatError(f"offered_qos_profiles entry {i}: {exc}") from None
    return out


def playback_qos(profiles: Sequence[TopicQos]) -> TopicQos:
    """The one profile a player offers for a topic recorded with ``profiles``.

    As ``ros2 bag play``: when all offers agree in the policies that decide compatibility
    (reliability, durability, deadline, liveliness and its lease) the first is used, otherwise
    (and when there is none) reliable/volatile keep-last 10. Unlike ``ros2 bag play`` a recorded
    history/depth is kept (depth 1 stays depth 1 for a transient-local reference)."""
    if not profiles:
        return TopicQos()
    first = profiles[0]
    key = (first.reliability, first.durability, first.deadline_ns, first.liveliness,
           first.liveliness_lease_duration_ns)
    if all((p.reliability, p.durability, p.deadline_ns, p.liveliness,
            p.liveliness_lease_duration_ns) == key for p in profiles[1:]):
        return first
    return TopicQos()


_OVERRIDE_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
                  "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")


def parse_qos_overrides(text: str, source: str = "QoS overrides") -> dict[str, TopicQos]:
    """``{topic: profile}`` of a ``ros2 bag play --qos-profile-overrides-path`` YAML file: a
    mapping from topic name to policies (``history``, ``depth``, ``reliability``,
    ``durability``, ``deadline``/``lifespan``/``liveliness_lease_duration`` as ``{sec, nsec}``,
    ``liveliness``, ``avoid_ros_namespace_conventions``); unset policies keep the defaults of
    :class:`TopicQos` (reliable, volatile, keep-last 10). Raises QosFormatError naming the topic
    and the policy."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise QosFormatError(f"{source} is not YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise QosFormatError(f"{source} must map topic names to QoS policies, got a "
                             f"{type(data).__name__}")
    out: dict[str, TopicQos] = {}
    for topic, policies in data.items():
        where = f"{source}: topic '{topic}'"
        if not isinstance(topic, str) or not isinstance(policies, dict):
            raise QosFormatError(f"{where}: expected a mapping of QoS policies")
        unknown = sorted(set(policies) - set(_OVERRIDE_KEYS))
        if unknown:
            raise QosFormatError(f"{where}: unknown QoS policies {unknown} (known: "
                                 f"{list(_OVERRIDE_KEYS)})")
        kwargs: dict = {}
        try:
            for field in ("history", "reliability", "durability", "liveliness"):
                if field in policies:
                    key = _policy_key(field, policies[field])
                    if key == "unknown":
                        raise QosFormatError(f"{field} '{policies[field]}' is not one of "
                                             f"{_POLICIES[field].short_keys()}")
                    kwargs[field] = key
            if "depth" in policies:
                depth = policies["depth"]
                if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
                    raise QosFormatError(f"depth {depth!r} is not an integer >= 0")
                kwargs["depth"] = depth
            for field in _DURATIONS:
                if field in policies:
                    kwargs[f"{field}_ns"] = _duration_ns(field, policies[field])
            if "avoid_ros_namespace_conventions" in policies:
                kwargs["avoid_ros_namespace_conventions"] = bool(
                    policies["avoid_ros_namespace_conventions"])
            out[topic if topic.startswith("/") else "/" + topic] = TopicQos(**kwargs)
        except (QosFormatError, ValueError, TypeError) as exc:
            raise QosFormatError(f"{where}: {exc}") from None
    return out
