"""dds_discovery: the participant profile of the runner and ilc-replay (announcement period),
where it applies, and that participants created with it still discover each other over real
DDS."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import pytest
from ilc_ros_common.dds_discovery import (
    ANNOUNCEMENT_PERIOD_S,
    HEARTBEAT_PERIOD_S,
    PROFILES_ENV,
    RANGE_ENV,
    SHM_SEGMENT_BYTES,
    TRANSPORT_ENV,
    discovery_env,
)

DOMAIN_ID = 79
NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_profile_written_and_named(tmp_path):
    env: dict[str, str] = {}
    assert discovery_env(env, tmp_path / "logs")
    path = tmp_path / "logs" / "fastdds_discovery.xml"
    assert env[PROFILES_ENV] == str(path)
    assert env[TRANSPORT_ENV] == "UDPv4"  # where the built-in transports apply (SUBNET)
    mine = {TRANSPORT_ENV: "SHM"}
    assert discovery_env(mine, tmp_path / "other") and mine[TRANSPORT_ENV] == "SHM"
    root = ET.parse(path).getroot()
    part = root.find("f:participant", NS)
    assert part.get("is_default_profile") == "true"
    lease = part.find("f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", NS)
    period = int(lease.find("f:sec", NS).text) + int(lease.find("f:nanosec", NS).text) * 1e-9
    assert period == pytest.approx(ANNOUNCEMENT_PERIOD_S) and period < 3.0
    writer = root.find("f:data_writer", NS)
    assert writer.get("is_default_profile") == "true"
    beat = writer.find("f:times/f:heartbeatPeriod", NS)
    period = int(beat.find("f:sec", NS).text) + int(beat.find("f:nanosec", NS).text) * 1e-9
    assert period == pytest.approx(HEARTBEAT_PERIOD_S) and period < 3.0
    # LOCALHOST (the default): the participant's shared memory has a segment a reference fits in
    shm = root.find("f:transport_descriptors/f:transport_descriptor", NS)
    assert shm.find("f:type", NS).text == "SHM"
    assert int(shm.find("f:segment_size", NS).text) == SHM_SEGMENT_BYTES >= 2 * 627_000
    used = part.find("f:rtps/f:userTransports/f:transport_id", NS).text
    assert used == shm.find("f:transport_id", NS).text


def test_no_shared_memory_transport_beyond_localhost(tmp_path):
    env = {RANGE_ENV: "SUBNET"}
    assert discovery_env(env, tmp_path)
    root = ET.parse(tmp_path / "fastdds_discovery.xml").getroot()
    assert root.find("f:transport_descriptors", NS) is None
    assert root.find("f:participant/f:rtps/f:userTransports", NS) is None
    assert env[TRANSPORT_ENV] == "UDPv4"


@pytest.mark.parametrize("env", [
    {PROFILES_ENV: "/etc/mine.xml"},
    {"FASTDDS_DEFAULT_PROFILES_FILE": "/etc/mine.xml"},
    {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"},
])
def test_user_settings_left_alone(tmp_path, env):
    before = dict(env)
    assert not discovery_env(env, tmp_path)
    assert env == before
    assert not (tmp_path / "fastdds_discovery.xml").exists()


@pytest.mark.parametrize("rmw", ["", "rmw_fastrtps_cpp"])
def test_fast_dds_default_gets_it(tmp_path, rmw):
    env = {"RMW_IMPLEMENTATION": rmw} if rmw else {}
    assert discovery_env(env, tmp_path)


PEER = textwrap.dedent("""
    import sys, time, rclpy
    from std_msgs.msg import Empty
    rclpy.init()
    node = rclpy.create_node(sys.argv[1])
    if sys.argv[1] == "early":
        node.create_subscription(Empty, "ilc_discovery_probe", lambda m: None, 10)
        print("up", flush=True)
        time.sleep(30)
    else:
        pub = node.create_publisher(Empty, "ilc_discovery_probe", 10)  # the writer profile
        t0 = time.monotonic()
        while pub.get_subscription_count() < 1 and time.monotonic() - t0 < 20:
            time.sleep(0.005)
        print(f"matched {pub.get_subscription_count()} after {time.monotonic() - t0:.3f}")
""")


def test_participants_with_the_profile_discover_each_other(tmp_path, ros_environment):
    """A participant created 2 s after another (past its initial announcements) matches it:
    the profile loads and leaves discovery working (range and domain from the environment)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    assert discovery_env(env, tmp_path)
    script = tmp_path / "peer.py"
    script.write_text(PEER)
    early = subprocess.Popen([sys.executable, str(script), "early"], env=env,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert early.stdout.readline().strip() == "up"
        subprocess.run(["sleep", "2"], check=True)
        late = subprocess.run([sys.executable, str(script), "late"], env=env, text=True,
                              capture_output=True, timeout=60)
        words = late.stdout.split()
        assert late.returncode == 0 and words[:2] == ["matched", "1"], late.stdout + late.stderr
        assert "XMLPARSER" not in late.stderr and "Error" not in late.stderr, late.stderr
    finally:
        early.kill()
        early.wait()
