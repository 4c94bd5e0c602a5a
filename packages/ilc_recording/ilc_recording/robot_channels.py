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
  joint state it comes from.
"""

from __future__ import annotations

from robot_path.link_frames import LinkFrames, LinkTransform
from robot_path.reference import JointReference
from robot_path.robot_description import urdf_text
from robot_path.robot_model import RobotModel

from ilc_recording.robot_view import RobotView
from ilc_recording.tf_messages import STRING_TYPE, TF_TYPE, string_message, tf_message

DESCRIPTION_TOPIC = "/robot_description"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
#: Topic -> message type of the robot's channels.
ROBOT_TOPICS = {DESCRIPTION_TOPIC: STRING_TYPE, TF_STATIC_TOPIC: TF_TYPE, TF_TOPIC: TF_TYPE}
#: Default of ``recording.tf_rate_hz``: link poses per second of joint-state time, Hz.
DEFAULT_TF_RATE_HZ = 50.0


class RobotChannels:
    """What every run file of ``robot`` shares: its link tree and its URDF.

    Args:
        robot: the controlled model (its description gives the links).
        tf_rate_hz: at most this many ``/tf`` messages per second of joint-state stamps (> 0).
    """

    def __init__(self, robot: RobotModel, tf_rate_hz: float = DEFAULT_TF_RATE_HZ) -> None:
        if not tf_rate_hz > 0:
            raise ValueError(f"recording.tf_rate_hz must be > 0 Hz, got {tf_rate_hz}")
        self.robot = robot
        self.frames = LinkFrames(robot)
        self.tf_rate_hz = float(tf_rate_hz)
        self.description = string_message(urdf_text(robot, self.frames))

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

    def on_reference(self, ref: JointReference, start_ns: int) -> None:
        """The file's reference, starting at ``start_ns`` (its ``header.stamp``, ns)."""
        self.view.set_reference(ref, start_ns)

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
