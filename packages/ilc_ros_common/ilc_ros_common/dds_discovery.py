"""Faster DDS discovery and repair for the project's processes (Fast DDS only; no ROS import).

Two Fast DDS defaults of 3 s cost seconds here, and :func:`discovery_env` gives a default profile
with shorter ones (a few small packets per second more on the loopback; topics, QoS and
discovery range unchanged) to the ROS runner and its node processes (``ilc-experiment``) and to
``ilc-replay``, whose end waits for its subscribers' acknowledgements. A profiles file or an RMW
the user chose is left alone.

* Participant announcements (``leaseAnnouncement``, :data:`ANNOUNCEMENT_PERIOD_S`): after its
  first announcements a participant announces itself every 3 s, and one created later is often
  matched only at the earlier one's next announcement (the runner's participant exists seconds
  before the node processes have imported theirs).
* Reliable writers' heartbeats (``heartbeatPeriod``, :data:`HEARTBEAT_PERIOD_S`): a joint state
  lost on the way (a full transport queue while the unpaced simulator publishes tens of
  thousands per second on a loaded machine) is sent again once the reader learns of it from a
  heartbeat; the learner, which needs every sample of a run, would wait up to 3 s for it.

* Shared-memory segment (:data:`SHM_SEGMENT_BYTES`, discovery range ``LOCALHOST`` only): with
  that range rmw_fastrtps gives every participant Fast DDS's shared-memory transport with its
  default 512 KB segment (and UDP on the loopback), whatever the environment says. A reference
  of the default scenario (over 600 KB) does not fit it and goes out in fragments, an order of
  magnitude slower. The profile adds a shared-memory transport with a larger segment, which
  Fast DDS then uses.

``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` (:data:`TRANSPORT`, unless the user set it) keeps Fast DDS
off shared memory where Fast DDS's built-in transports apply (discovery range ``SUBNET``; a
SIGKILLed node leaves its shared-memory port behind). With the range ``LOCALHOST``
rmw_fastrtps replaces the built-in transports by its own shared memory + UDP, so it has no
effect there (docs/faults.md).
"""

from __future__ import annotations

from collections.abc import MutableMapping
from pathlib import Path

from robot_path.stamps import ns_int, sec_nanosec_int

#: Fast DDS 2.x reads its default XML profiles from this variable (3.x: FASTDDS_...).
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
USER_SETTINGS = (PROFILES_ENV, "FASTDDS_DEFAULT_PROFILES_FILE")
FAST_DDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
#: Fast DDS's built-in transports for the runner and its children (its default adds shared memory).
TRANSPORT_ENV = "FASTDDS_BUILTIN_TRANSPORTS"
TRANSPORT = "UDPv4"
#: Participant announcement period, s (Fast DDS default 3 s; the lease stays 20 s).
ANNOUNCEMENT_PERIOD_S = 0.25
#: Reliable writers' heartbeat period, s (Fast DDS default 3 s): how soon a reader learns of a
#: sample it missed and asks for it again.
HEARTBEAT_PERIOD_S = 0.1
#: Shared-memory segment per participant, bytes (Fast DDS default 512 KB): a reference of about
#: 18,000 points (18 s of motion at 1 kHz) fits whole.
SHM_SEGMENT_BYTES = 4 * 1024 * 1024
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"

_SHM_TRANSPORT = f"""  <transport_descriptors>
    <transport_descriptor>
      <transport_id>ilc_experiment_shm</transport_id>
      <type>SHM</type>
      <segment_size>{SHM_SEGMENT_BYTES}</segment_size>
    </transport_descriptor>
  </transport_descriptors>
"""
_SHM_USE = """      <userTransports><transport_id>ilc_experiment_shm</transport_id></userTransports>
"""


def _duration(tag: str, seconds: float, indent: int) -> str:
    """A Fast DDS duration element ``<tag>`` of ``seconds`` s (whole seconds and nanoseconds),
    indented by ``indent`` spaces."""
    sec, nanosec = sec_nanosec_int(ns_int(seconds))
    pad = " " * indent
    return (f"{pad}<{tag}>\n{pad}  <sec>{sec}</sec>\n{pad}  <nanosec>{nanosec}</nanosec>\n"
            f"{pad}</{tag}>")


def profile_xml(localhost: bool = True) -> str:
    """The profile; ``localhost``: with the larger shared-memory segment (discovery range
    ``LOCALHOST``, where rmw_fastrtps uses shared memory anyway)."""
    shm_note = (f"; shared memory with a {SHM_SEGMENT_BYTES // 1024 ** 2} MB segment, so that a "
                "reference goes out whole" if localhost else "")
    transports, use = (_SHM_TRANSPORT, _SHM_USE) if localhost else ("", "")
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by ilc_ros_common/dds_discovery.py: participants announce every
     {ANNOUNCEMENT_PERIOD_S} s, so that processes started seconds apart match at once, and
     reliable writers send heartbeats every {HEARTBEAT_PERIOD_S} s, so that a lost sample is
     repaired at once{shm_note}. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
{transports}  <participant profile_name="ilc_experiment_discovery" is_default_profile="true">
    <rtps>
{use}      <builtin>
        <discovery_config>
{_duration("leaseAnnouncement", ANNOUNCEMENT_PERIOD_S, 10)}
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="ilc_experiment_writers" is_default_profile="true">
    <times>
{_duration("heartbeatPeriod", HEARTBEAT_PERIOD_S, 6)}
    </times>
  </data_writer>
</profiles>
"""


#: The profile as the runner writes it on one machine (``LOCALHOST``).
PROFILE_XML = profile_xml()


def discovery_env(env: MutableMapping[str, str], directory: Path) -> bool:
    """Point ``env`` at the profile (written into ``directory`` as ``fastdds_discovery.xml``)
    unless it names a profiles file already or another RMW than Fast DDS; True if it did. Then
    also :data:`TRANSPORT_ENV` = :data:`TRANSPORT`, unless ``env`` sets it. The shared-memory
    segment is set for the discovery range ``LOCALHOST`` (``env``'s, default ``LOCALHOST``)."""
    if any(env.get(k) for k in USER_SETTINGS) or \
            env.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS:
        return False
    env.setdefault(TRANSPORT_ENV, TRANSPORT)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "fastdds_discovery.xml"
    path.write_text(profile_xml(env.get(RANGE_ENV, "LOCALHOST") == "LOCALHOST"))
    env[PROFILES_ENV] = str(path)
    return True
