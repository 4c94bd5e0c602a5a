"""The robot in every run file: its description and the link poses of the arm and its ghost.

Pure (no rclpy). For one robot, :class:`RobotChannels` holds what all files share (the link
tree, the URDF); per file, :class:`RunRobot` turns the run's reference and joint states into the
messages a 3D viewer (Foxglove, RViz) needs, as CDR bytes (:mod:`ilc_recording.tf_messages`):

* ``/robot_description`` (``std_msgs/String``, transient local): the URDF
  (:mod:`robot_path.robot_description`), first in the file;
* ``/tf_static`` (``tf2_msgs/TFMessage``, transient local): the links no controlled joint moves,
  each message with all of them so far, as a static transform broadcaster sends them;
* ``/tf`` (``tf2_msgs/TFMessage``): the moving links of the measured arm and of the reference's
  ghost under ``reference/`` (:class:`ilc_recording.robot_view.RobotView` decides what a frame
  shows), at most ``tf_rate_hz`` per second of joint-state stamps, each transform stamped as the
  joint state it comes from;
* ``/ilc/tool_path`` (``nav_msgs/Path``, transient local): the tool's path of the reference
  (pose of the tool link, :func:`tool_link`, in the tree's fixed frame), sampled at
  ``tf_rate_hz``, once per reference, stamped at the times the reference passes them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from robot_path.description import chain_tip
from robot_path.jtc_interpolation import interpolate_reference
from robot_path.link_frames import WORLD, LinkFrames, LinkTransform
from robot_path.reference import JointReference
from robot_path.robot_description import urdf_text
from robot_path.robot_model import RobotModel

from ilc_recording.robot_view import RobotView
from ilc_recording.tf_messages import (
    PATH_TYPE,
    STRING_TYPE,
    TF_TYPE,
    path_message,
    string_message,
    tf_message,
)

DESCRIPTION_TOPIC = "/robot_description"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
TOOL_PATH_TOPIC = "/ilc/tool_path"
#: Topic -> message type of the robot's channels.
ROBOT_TOPICS = {DESCRIPTION_TOPIC: STRING_TYPE, TF_STATIC_TOPIC: TF_TYPE, TF_TOPIC: TF_TYPE,
                TOOL_PATH_TOPIC: PATH_TYPE}
#: Default of ``recording.tf_rate_hz``: link poses per second of joint-state time, Hz.
DEFAULT_TF_RATE_HZ = 50.0


def tool_link(robot: RobotModel, frames: LinkFrames) -> str:
    """The link whose path is drawn: from the tip of the controlled chain
    (:func:`robot_path.description.chain_tip`) down the links fixed to it while there is
    exactly one (``tool0``, a flange), not into a gripper's fingers."""
    q0 = np.zeros(len(frames.joint_names))
    children: dict[str, list[str]] = {}
    for t in frames.transforms(q0, static=True) + frames.transforms(q0, static=False):
        children.setdefault(t.parent, []).append(t.child)
    link = chain_tip(robot.model)
    while len(children.get(link, [])) == 1:
        link = children[link][0]
    return link


def fixed_frame(frames: LinkFrames) -> str:
    """The frame at the top of the tree: ``world`` when the root link sits away from it."""
    static = frames.transforms(np.zeros(len(frames.joint_names)), static=True)
    return WORLD if any(t.parent == WORLD for t in static) else frames.root


class RobotChannels:
    """What every run file of ``robot`` shares: its link tree and its URDF.

    Args:
        robot: the controlled model (its description gives the links).
        tf_rate_hz: at most this many ``/tf`` messages per second of joint-state stamps (> 0).
    """

    def __init__(self, robot: RobotModel, tf_rate_hz: float = DEFAULT_TF_RATE_HZ) -> None:
        if not tf_rate_hz > 0:
            raise ValueError(f"the link-pose rate (tf_rate_hz) must be > 0 Hz, got "
                             f"{tf_rate_hz}")
        self.robot = robot
        self.frames = LinkFrames(robot)
        self.tf_rate_hz = float(tf_rate_hz)
        self.description = string_message(urdf_text(robot, self.frames))
        self.tool = tool_link(robot, self.frames)
        self.fixed_frame = fixed_frame(self.frames)

    def tool_path(self, ref: JointReference, start_ns: int) -> bytes:
        """The ``/ilc/tool_path`` message of reference ``ref`` starting at ``start_ns`` (ns):
        the tool link's pose every 1/``tf_rate_hz`` s of the reference and at its end."""
        period = 1.0 / self.tf_rate_hz
        t = np.append(np.arange(0.0, float(ref.t[-1]), period), float(ref.t[-1]))
        q, _, _ = interpolate_reference(ref.t, ref.positions, ref.velocities,
                                        ref.accelerations, t)
        poses = [self.frames.world_poses(qk)[self.tool] for qk in q]
        rotations = [_quaternion(p.rotation) for p in poses]
        return path_message(self.fixed_frame, start_ns + np.round(t * 1e9).astype(np.int64),
                            [p.translation for p in poses], rotations)

    def run(self) -> RunRobot:
        """The robot's messages for one new file."""
        return RunRobot(self)


class RunRobot:
    """The robot's messages in one file: call :meth:`start` before its first message, then
    :meth:`on_reference` and :meth:`on_joint_state` with the file's messages in order."""

    def __init__(self, channels: RobotChannels) -> None:
        self.channels = channels
        self.view = RobotView(channels.frames, channels.tf_rate_hz)
        self.started = False
        self._static: list[LinkTransform] = []

    def start(self) -> list[tuple[str, bytes]]:
        """The messages a file starts with: the description."""
        self.started = True
        return [(DESCRIPTION_TOPIC, self.channels.description)]

    def on_reference(self, ref: JointReference, start_ns: int) -> list[tuple[str, bytes]]:
        """The file's reference, starting at ``start_ns`` (its ``header.stamp``, ns): its tool
        path (a reference in another joint order is set in the model's first)."""
        self.view.set_reference(ref, start_ns)
        ref = self.view.reference
        return [(TOOL_PATH_TOPIC, self.channels.tool_path(ref, start_ns))]

    def due(self, stamp_ns: int) -> bool:
        """True if a joint state stamped ``stamp_ns`` gives link poses (the rate allows it)."""
        return self.view.due(stamp_ns)

    def on_joint_state(self, stamp_ns: int, names, position) -> list[tuple[str, bytes]]:
        """``/tf_static`` (when it grew) and ``/tf`` for one joint state, or nothing (too soon,
        not this robot's joints)."""
        frames = self.view.on_joint_state(stamp_ns, names, position)
        if frames is None:
            return []
        out = []
        if frames.static:
            self._static += frames.static
            out.append((TF_STATIC_TOPIC, tf_message(stamp_ns, self._static)))
        out.append((TF_TOPIC, tf_message(stamp_ns, frames.moving)))
        return out


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    q = pin.Quaternion(rotation).normalized()
    return np.array([q.x, q.y, q.z, q.w])
