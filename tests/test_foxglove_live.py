"""The live Foxglove view (``ilc_foxglove``) over its real WebSocket protocol (domain 67).

A real client (the ``websockets`` package, subprotocol ``foxglove.sdk.v1``) connects while the
simulator and the planner run the 2-DOF scenario over DDS, subscribes to every channel and
decodes what it gets with the schemas the server advertises (protobuf for the SDK's
``foxglove.FrameTransforms``, ROS 2 CDR for the forwarded topics). The link poses it receives,
chained from ``/tf_static`` and ``/tf``, equal pinocchio's forward kinematics of the joint state
with the same stamp to 1e-9 m.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time

import numpy as np
import pinocchio as pin
import pytest
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from ilc_foxglove.foxglove_node import FoxgloveNode
from ilc_recording.robot_view import REFERENCE_PREFIX
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from robot_path.link_frames import LinkTransform, chain_poses
from robot_sim.sim_node import SimNode
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 67
SUBPROTOCOL = "foxglove.sdk.v1"


def _link_transform(t) -> LinkTransform:
    """A decoded ``foxglove.FrameTransform`` as the project's LinkTransform."""
    p, r = t.translation, t.rotation
    return LinkTransform(t.parent_frame_id, t.child_frame_id, np.array([p.x, p.y, p.z]),
                         np.array([r.x, r.y, r.z, r.w]))


def _protobuf_class(channel: dict):
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def _client(port: int, seconds: float, got: dict[str, list], channels: dict) -> None:
    """Subscribe to every advertised channel for ``seconds``; messages by topic as
    (log time ns, payload bytes)."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        by_sub: dict[int, str] = {}
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                msg = await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(msg, str):
                data = json.loads(msg)
                if data["op"] == "advertise":
                    subs = []
                    for ch in data["channels"]:
                        sub = len(by_sub) + len(subs) + 1
                        channels[ch["topic"]] = ch
                        by_sub[sub] = ch["topic"]
                        subs.append({"id": sub, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            assert msg[0] == 0x01, f"unexpected binary opcode {msg[0]}"
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            got.setdefault(by_sub[sub], []).append((log_time, bytes(msg[13:])))


@pytest.fixture
def live(make_ros, planar2_file):
    """The simulator and the planner running the 2-DOF scenario, with a Foxglove server."""
    h = make_ros(DOMAIN_ID, planar2_file)
    port = [Parameter("foxglove.port", Parameter.Type.INTEGER, 0),
            Parameter("foxglove.tf_rate_hz", Parameter.Type.DOUBLE, 50.0)]
    fox = h.add(FoxgloveNode(context=h.context, parameter_overrides=port))
    return h, fox


def test_a_client_sees_the_arm_its_ghost_and_the_topics(live):
    h, fox = live
    got: dict[str, list] = {}
    channels: dict[str, dict] = {}
    client = threading.Thread(target=asyncio.run, args=(_client(fox.port, 12.0, got, channels),))
    client.start()
    time.sleep(1.0)  # the client is subscribed before the robot moves
    h.add(SimNode(context=h.context))
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    client.join(30.0)
    h.assert_alive()
    assert {"/joint_states", "/tf", "/tf_static", "/robot_description",
            "/joint_trajectory_controller/joint_trajectory", "/diagnostics"} <= set(channels)
    assert channels["/joint_states"]["encoding"] == "cdr"
    assert channels["/joint_states"]["schemaEncoding"] == "ros2msg"
    assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"

    urdf = deserialize_message(got["/robot_description"][-1][1], String).data
    frames = fox.view.frames
    for link in frames.link_names:
        assert f'<link name="{link}">' in urdf
    assert pin.buildModelFromXML(urdf).nq == len(frames.joint_names)

    tf_class = _protobuf_class(channels["/tf"])
    static = [t for _, data in got["/tf_static"] for t in tf_class.FromString(data).transforms]
    moving = [tf_class.FromString(data) for _, data in got["/tf"]]
    assert len(moving) >= 20, f"only {len(moving)} /tf updates in a run"
    children = {t.child_frame_id for t in static} | {t.child_frame_id for t in moving[-1]
                                                      .transforms}
    links = set(frames.link_names) - {frames.root}
    assert links <= children, f"links without a pose: {links - children}"
    assert {REFERENCE_PREFIX + n for n in frames.link_names} <= children  # the ghost

    states = {}
    for _, data in got["/joint_states"]:
        js = deserialize_message(data, JointState)
        states[js.header.stamp.sec * 1_000_000_000 + js.header.stamp.nanosec] = js
    checked = 0
    for update in moving[-10:]:
        stamp = update.transforms[0].timestamp
        js = states[stamp.seconds * 1_000_000_000 + stamp.nanos]
        q = np.array([js.position[list(js.name).index(n)] for n in frames.joint_names])
        poses = chain_poses([_link_transform(t) for t in static + list(update.transforms)],
                            frames.root)
        expected = frames.world_poses(q)
        for link in frames.link_names:
            err = np.abs(poses[link].homogeneous - expected[link].homogeneous).max()
            assert err < 1e-9, f"link {link}: {err:.3g} from forward kinematics"
            checked += 1
    assert checked >= 10 * len(frames.link_names)
