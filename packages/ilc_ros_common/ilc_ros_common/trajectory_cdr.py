"""Old import path of :mod:`ilc_ros_common.speedups.trajectory_cdr` (used by the node files)."""

from ilc_ros_common.speedups.trajectory_cdr import *  # noqa: F403
