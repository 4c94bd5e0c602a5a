"""Faster DDS discovery and repair between the ROS runner and its node processes (Fast DDS only).

Two Fast DDS defaults of 3 s cost seconds here, and :func:`discovery_env` gives the runner and
its children a default profile with shorter ones (a few small packets per second more on the
loopback; topics, QoS and discovery range unchanged). A profiles file or an RMW the user chose
is left alone.

* Participant announcements (``leaseAnnouncement``, :data:`ANNOUNCEMENT_PERIOD_S`): after its
  first announcements a participant announces itself every 3 s, and one created later was often
  matched only at the earlier one's next announcement: 1-2.5 s of the start-up (the runner's
  participant exists seconds before the node processes have imported theirs).
* Reliable writers' heartbeats (``heartbeatPeriod``, :data:`HEARTBEAT_PERIOD_S`): a joint state
  lost on the way (a full transport queue while the unpaced simulator publishes tens of
  thousands per second on a loaded machine) is sent again once the reader learns of it from a
  heartbeat; the learner, which needs every sample of a run, waited up to 3 s for it.

With it, Fast DDS stays off shared memory (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, :data:`TRANSPORT`,
unless the user set that): a node killed with SIGKILL leaves its shared-memory port behind, and a
restarted node that took the same port number could stay deaf for good to writers that had the old
one open. Seen in the chaos test: a respawned learner got no joint state for 100 s while a fresh
subscriber got them (and, before, a respawned planner's start gate stayed shut for 120 s, probably
for the same reason). The nodes' messages are small (a joint state is about 200 bytes); UDP on the
loopback carries them.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from pathlib import Path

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

PROFILE_XML = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by ilc-experiment (ilc_experiment/dds_discovery.py): participants announce every
     {ANNOUNCEMENT_PERIOD_S} s, so that processes started seconds apart match at once, and
     reliable writers send heartbeats every {HEARTBEAT_PERIOD_S} s, so that a lost sample is
     repaired at once. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="ilc_experiment_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>{round(ANNOUNCEMENT_PERIOD_S * 1e9)}</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="ilc_experiment_writers" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>{round(HEARTBEAT_PERIOD_S * 1e9)}</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


def discovery_env(env: MutableMapping[str, str], directory: Path) -> bool:
    """Point ``env`` at the profile (written into ``directory`` as ``fastdds_discovery.xml``)
    unless it names a profiles file already or another RMW than Fast DDS; True if it did. Then
    also :data:`TRANSPORT_ENV` = :data:`TRANSPORT`, unless ``env`` sets it."""
    if any(env.get(k) for k in USER_SETTINGS) or \
            env.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS:
        return False
    env.setdefault(TRANSPORT_ENV, TRANSPORT)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "fastdds_discovery.xml"
    path.write_text(PROFILE_XML)
    env[PROFILES_ENV] = str(path)
    return True
