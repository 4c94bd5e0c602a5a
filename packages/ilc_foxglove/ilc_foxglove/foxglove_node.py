"""ROS 2 node ``ilc_foxglove``: serves the loop live to Foxglove over its WebSocket protocol.

Connect Foxglove to ``ws://<host>:<foxglove.port>``. The node forwards the loop's topics as they
arrive, their CDR bytes untouched (``ros2msg`` schemas: the same definitions the recordings
carry), and adds what a 3D panel needs: ``/robot_description`` (the URDF,
:mod:`robot_path.robot_description`) and the link poses on ``/tf`` (``foxglove.FrameTransforms``,
the SDK's own schema) for the measured arm and the reference's ghost under ``reference/``
(:class:`ilc_recording.robot_view.RobotView`, the same view as in the recordings), at most
``foxglove.tf_rate_hz`` per second, and the reference's tool path on ``/ilc/tool_path``
(``nav_msgs/Path``, :mod:`ilc_recording.robot_channels`). Static transforms, the description
and the tool path are sent again to every client that subscribes to them. Mesh URIs
(``package://``) are served from the description's packages. Works the same against a real
robot's driver: it only listens.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
from typing import Any

import foxglove
from foxglove.channels import FrameTransformsChannel
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
from ilc_recording.msg_definitions import full_definition, type_name_of
from ilc_recording.robot_channels import (
    DESCRIPTION_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    TOOL_PATH_TOPIC,
    RobotChannels,
)
from ilc_recording.robot_view import RobotView
from ilc_recording.ros_cli import split_ros_args
from ilc_ros_common.conversions import msg_to_reference
from ilc_ros_common.node_main import run_node
from ilc_ros_common.open_subscription import create_open_subscription
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.topics import LOOP_TOPICS
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message
from robot_path.description import DescriptionError
from robot_path.link_frames import LinkTransform
from robot_path.params import ROBOT_PATH_PARAMS, ParamSpec, robot_from_params
from robot_path.robot_description import mesh_file
from robot_path.stamps import ns_from_sec_nanosec
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

FOXGLOVE_PARAMS = (
    ParamSpec("foxglove.port", 8765, "TCP port of the Foxglove WebSocket server (0: any free)"),
    ParamSpec("foxglove.host", "127.0.0.1",
              "address the server binds to (0.0.0.0 to reach it from another machine)"),
    ParamSpec("foxglove.tf_rate_hz", 30.0, "link poses per second of joint-state time, Hz"),
)

def _ros_channel(topic: str, msg_class: type) -> foxglove.Channel:
    name = type_name_of(msg_class)
    schema = foxglove.Schema(name=name, encoding="ros2msg",
                             data=full_definition(name).encode())
    return foxglove.Channel(topic, schema=schema, message_encoding="cdr")


def _frame_transforms(stamp_ns: int, transforms: list[LinkTransform]) -> FrameTransforms:
    ts = Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=ts, parent_frame_id=t.parent, child_frame_id=t.child,
                       translation=Vector3(x=float(t.translation[0]), y=float(t.translation[1]),
                                           z=float(t.translation[2])),
                       rotation=Quaternion(x=float(t.rotation[0]), y=float(t.rotation[1]),
                                           z=float(t.rotation[2]), w=float(t.rotation[3])))
        for t in transforms])


def serve_asset(uri: str) -> bytes | None:
    """A mesh the description names (``package://`` or a file), None if there is none."""
    try:
        return mesh_file(uri).read_bytes()
    except (DescriptionError, OSError):
        return None


class _Resend(foxglove.ServerListener):
    """Sends the latched channels (description, static transforms) again on subscription."""

    def __init__(self, node: FoxgloveNode) -> None:
        self.node = node

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if channel.topic in (DESCRIPTION_TOPIC, TF_STATIC_TOPIC, TOOL_PATH_TOPIC):
            self.node.resend_latched()


class FoxgloveNode(Node):
    """The live Foxglove server of one robot (``robot.*`` parameters name it)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("ilc_foxglove", **node_kwargs)
        self.params = declare_specs(self, ROBOT_PATH_PARAMS, FOXGLOVE_PARAMS)
        robot = robot_from_params(self.params)
        rate = float(self.params["foxglove.tf_rate_hz"])
        self.robot = RobotChannels(robot, rate)  # the link tree, the URDF, the tool link
        self.view = RobotView(self.robot.frames, rate)
        self._static: FrameTransforms | None = None
        self._static_links: list[LinkTransform] = []
        self._tool_path: bytes | None = None
        self._description = self.robot.description
        self.server = foxglove.start_server(
            name="ilc", host=str(self.params["foxglove.host"]),
            port=int(self.params["foxglove.port"]), server_listener=_Resend(self),
            asset_handler=serve_asset)
        self.description = _ros_channel(DESCRIPTION_TOPIC, String)
        self.tf = FrameTransformsChannel(TF_TOPIC)
        self.tf_static = FrameTransformsChannel(TF_STATIC_TOPIC)
        self.tool_path = _ros_channel(TOOL_PATH_TOPIC, Path)
        self.description.log(self._description)
        self.channels = {}
        for topic, msg_class, qos in LOOP_TOPICS:  # forwarded as they are
            resolved = self.resolve_topic_name(topic)
            self.channels[topic] = _ros_channel(resolved, msg_class)
            callback = partial(self._on_message, topic, msg_class)
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                create_open_subscription(self, msg_class, topic, callback, qos, raw=True)
            else:
                self.create_subscription(msg_class, topic, callback, qos, raw=True)
        self.get_logger().info(f"Foxglove server for '{robot.name}' on ws://"
                               f"{self.params['foxglove.host']}:{self.port}")

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self.server.port)

    def resend_latched(self) -> None:
        self.description.log(self._description)
        if self._static is not None:
            self.tf_static.log(self._static)
        if self._tool_path is not None:
            self.tool_path.log(self._tool_path)

    def _on_message(self, topic: str, msg_class: type, data: bytes) -> None:
        self.channels[topic].log(data)
        try:
            if msg_class is JointState:
                self._on_joint_state(deserialize_message(data, JointState))
            elif msg_class is JointTrajectory:
                msg = deserialize_message(data, JointTrajectory)
                stamp = msg.header.stamp
                start = int(ns_from_sec_nanosec(stamp.sec, stamp.nanosec))
                self.view.set_reference(msg_to_reference(msg), start)
                self._tool_path = self.robot.tool_path(self.view.reference, start)
                self.tool_path.log(self._tool_path)
        except ValueError as e:  # a malformed reference or joint state: shown raw, not in 3D
            self.get_logger().warn(f"not shown in 3D: {topic}: {e}", throttle_duration_sec=5.0)

    def _on_joint_state(self, msg: JointState) -> None:
        stamp = int(ns_from_sec_nanosec(msg.header.stamp.sec, msg.header.stamp.nanosec))
        frames = self.view.on_joint_state(stamp, msg.name, msg.position)
        if frames is None:
            return
        if frames.static:
            self._static_links += frames.static
            self._static = _frame_transforms(stamp, self._static_links)
            self.tf_static.log(self._static, log_time=stamp)
        self.tf.log(_frame_transforms(stamp, frames.moving), log_time=stamp)

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """``ilc-foxglove [--ros-args --params-file SCENARIO.yaml -p foxglove.port:=PORT ...]``."""
    argv = list(sys.argv if args is None else ["ilc-foxglove", *args])
    own, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(
        prog="ilc-foxglove", description=__doc__.splitlines()[0],
        epilog="ROS parameters (after --ros-args): the robot.* of a scenario file, "
               + ", ".join(f"{s.name} (default {s.default})" for s in FOXGLOVE_PARAMS))
    parser.parse_args(own)
    raise SystemExit(run_node(FoxgloveNode, ros_args, prog="ilc-foxglove"))


if __name__ == "__main__":
    main()
