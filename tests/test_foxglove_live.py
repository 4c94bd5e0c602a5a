"""The live Foxglove view (``ilc_foxglove``) over its real WebSocket protocol (domains 67, 66).

A real client (:mod:`ilc_foxglove.testing`: the ``websockets`` package, subprotocol
``foxglove.sdk.v1``) subscribes to every channel and decodes what it gets with the schemas the
server advertises (protobuf for the SDK's ``foxglove.FrameTransforms``, ROS 2 CDR for the
forwarded topics): once against the node beside the simulator and the planner running the 2-DOF
scenario over DDS, once against ``ilc-experiment --foxglove PORT`` (the runner starts the node
as one more process). The link poses it receives, chained from ``/tf_static`` and ``/tf``, equal
pinocchio's forward kinematics of the joint state with the same stamp to 1e-9 m.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import numpy as np
import pinocchio as pin
import pytest
from ilc_experiment.scenario import load_scenario
from ilc_foxglove.foxglove_node import FoxgloveNode
from ilc_foxglove.testing import ClientThread, link_transforms, protobuf_class, stamp_ns
from ilc_interfaces.msg import ModelCorrection
from ilc_recording.robot_view import REFERENCE_PREFIX
from nav_msgs.msg import Path
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from robot_path.link_frames import LinkFrames, chain_poses
from robot_sim.sim_node import SimNode
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from topt_planner.planner_node import PlannerNode

DOMAIN_ID = 67
RUNNER_DOMAIN_ID = 66


def check_live_view(client: ClientThread, frames: LinkFrames) -> None:
    """What a client got shows the robot: the channels, the URDF, the tool path, every link's
    pose (and the ghost's) from /tf_static and /tf, equal to forward kinematics of the joint
    state with the same stamp for the last 10 updates."""
    assert client.error is None, client.error
    got, channels = client.got, client.channels
    assert {"/joint_states", "/tf", "/tf_static", "/robot_description", "/ilc/tool_path",
            "/joint_trajectory_controller/joint_trajectory", "/diagnostics"} <= set(channels)
    path = deserialize_message(got["/ilc/tool_path"][-1][1], Path)  # the reference's
    assert path.header.frame_id == frames.root and len(path.poses) >= 20
    assert channels["/joint_states"]["encoding"] == "cdr"
    assert channels["/joint_states"]["schemaEncoding"] == "ros2msg"
    assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
    assert channels["/ilc/model_correction"]["schemaName"] == "ilc_interfaces/msg/ModelCorrection"

    urdf = deserialize_message(got["/robot_description"][-1][1], String).data
    for link in frames.link_names:
        assert f'<link name="{link}">' in urdf
    assert pin.buildModelFromXML(urdf).nq == len(frames.joint_names)

    tf_class = protobuf_class(channels["/tf"])
    static = [t for _, data in got["/tf_static"]
              for t in link_transforms(tf_class.FromString(data))]
    moving = [tf_class.FromString(data) for _, data in got["/tf"]]
    assert len(moving) >= 20, f"only {len(moving)} /tf updates in a run"
    children = {t.child for t in static} | {t.child_frame_id for t in moving[-1].transforms}
    links = set(frames.link_names) - {frames.root}
    assert links <= children, f"links without a pose: {links - children}"
    assert {REFERENCE_PREFIX + n for n in frames.link_names} <= children  # the ghost

    states = {}
    for _, data in got["/joint_states"]:
        js = deserialize_message(data, JointState)
        states[js.header.stamp.sec * 1_000_000_000 + js.header.stamp.nanosec] = js
    checked = 0
    for update in moving[-10:]:
        js = states[stamp_ns(update)]
        q = np.array([js.position[list(js.name).index(n)] for n in frames.joint_names])
        poses = chain_poses(static + link_transforms(update), frames.root)
        expected = frames.world_poses(q)
        for link in frames.link_names:
            err = np.abs(poses[link].homogeneous - expected[link].homogeneous).max()
            assert err < 1e-9, f"link {link}: {err:.3g} from forward kinematics"
            checked += 1
    assert checked >= 10 * len(frames.link_names)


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
    client = ClientThread(fox.port, 12.0)
    client.start()
    time.sleep(1.0)  # the client is subscribed before the robot moves
    h.add(SimNode(context=h.context))
    h.add(PlannerNode(context=h.context, parameter_overrides=h.sim_time_on()))
    client.join(30.0)
    h.assert_alive()
    check_live_view(client, fox.view.frames)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_runner_serves_the_live_view(ros_environment, tmp_path):
    """``ilc-experiment --foxglove PORT``: the client connects while the experiment runs (the
    first reference waits for the server as for the recorder) and sees it to the end."""
    port = _free_port()
    cmd = [sys.executable, "-m", "ilc_experiment.experiment", "--mode", "ros", "--scenario",
           "planar2_payload", "--iterations", "2", "--out", str(tmp_path), "--no-oracle",
           "--no-video", "--domain-id", str(RUNNER_DOMAIN_ID), "--foxglove", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, ROS_DOMAIN_ID=str(RUNNER_DOMAIN_ID)))
    client = ClientThread(port, 120.0, connect_timeout=60.0)  # until the server closes
    client.start()
    try:
        output, _ = proc.communicate(timeout=180)
    finally:
        proc.kill()
    client.join(10.0)
    assert proc.returncode == 0, output
    assert f"open ws://localhost:{port} in Foxglove" in output, output
    check_live_view(client, LinkFrames(load_scenario("planar2_payload").robot))
    states = client.got["/joint_states"]
    assert len(states) > 1000, f"only {len(states)} joint states: the view missed the runs"
    corrections = [deserialize_message(d, ModelCorrection)
                   for _, d in client.got.get("/ilc/model_correction", [])]
    assert [c.iteration for c in corrections][-1:] == [1], "the last correction not forwarded"
