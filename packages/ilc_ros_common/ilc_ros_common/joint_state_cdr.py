"""Old import path of :mod:`ilc_ros_common.speedups.joint_state_cdr` (used by the node files)."""

from ilc_ros_common.speedups.joint_state_cdr import *  # noqa: F403
