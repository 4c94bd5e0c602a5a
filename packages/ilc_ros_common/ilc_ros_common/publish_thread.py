"""Old import path of :mod:`ilc_ros_common.speedups.publish_thread` (used by the node files)."""

from ilc_ros_common.speedups.publish_thread import *  # noqa: F403
