"""Faster DDS discovery between the ROS runner and the node processes it starts (Fast DDS only).

After its first announcements, a Fast DDS participant announces itself every 3 s (the default
``leaseAnnouncement``), and a participant created later was often matched only at the earlier
one's next announcement: 1-2 s of the start-up on this machine (the runner's participant exists
seconds before the node processes have imported theirs). :func:`discovery_env` gives the runner
and its children a default participant profile that announces every
:data:`ANNOUNCEMENT_PERIOD_S` instead: a few small packets per second on the discovery
locators, nothing else changes (topics, QoS, discovery range). A profiles file or an RMW the
user chose is left alone.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from pathlib import Path

#: Fast DDS 2.x reads its default XML profiles from this variable (3.x: FASTDDS_...).
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
USER_SETTINGS = (PROFILES_ENV, "FASTDDS_DEFAULT_PROFILES_FILE")
FAST_DDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
#: Participant announcement period, s (Fast DDS default 3 s; the lease stays 20 s).
ANNOUNCEMENT_PERIOD_S = 0.25

PROFILE_XML = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by ilc-experiment (ilc_experiment/dds_discovery.py): participants announce every
     {ANNOUNCEMENT_PERIOD_S} s, so that processes started seconds apart match at once. -->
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
</profiles>
"""


def discovery_env(env: MutableMapping[str, str], directory: Path) -> bool:
    """Point ``env`` at the profile (written into ``directory`` as ``fastdds_discovery.xml``)
    unless it names a profiles file already or another RMW than Fast DDS; True if it did."""
    if any(env.get(k) for k in USER_SETTINGS) or \
            env.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS:
        return False
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "fastdds_discovery.xml"
    path.write_text(PROFILE_XML)
    env[PROFILES_ENV] = str(path)
    return True
