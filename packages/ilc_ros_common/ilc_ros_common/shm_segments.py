"""Old import path of :mod:`ilc_ros_common.speedups.shm_segments` (used by test_bag_io)."""

from ilc_ros_common.speedups.shm_segments import *  # noqa: F403
