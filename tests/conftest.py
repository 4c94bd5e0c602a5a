"""Fixtures of the integration tests (real rclpy over DDS, discovery on localhost).

The ROS harness (``ros``, ``make_ros``: own rclpy context and ``ROS_DOMAIN_ID`` per harness,
80-99 here, an executor thread, a :class:`~ilc_ros_common.testing.Probe` recording what the
nodes publish) is the ``ilc_ros_common.testing`` plugin shared with the package tests
(``-p ilc_ros_common.testing`` in pyproject.toml).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "packages" / "ilc_bringup" / "config"


@pytest.fixture
def planar2_file() -> Path:
    """The 2-DOF test scenario's params file."""
    return CONFIG_DIR / "planar2_payload.yaml"
