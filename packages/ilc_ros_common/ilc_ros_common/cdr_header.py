"""Old import path of :mod:`ilc_ros_common.speedups.cdr_header` (used by the node files)."""

from ilc_ros_common.speedups.cdr_header import *  # noqa: F403
