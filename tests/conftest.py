"""Fixtures of the integration tests (real rclpy over DDS, discovery on localhost).

The ROS harness (``ros``, ``make_ros``: own rclpy context and ``ROS_DOMAIN_ID`` per harness,
80-99 here, an executor thread, a :class:`~ilc_ros_common.testing.Probe` recording what the
nodes publish) is the ``ilc_ros_common.testing`` plugin shared with the package tests
(``-p ilc_ros_common.testing`` in pyproject.toml).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "packages" / "ilc_bringup" / "config"


def teleported(scenario: Path, directory: Path) -> Path:
    """A test-only copy of ``scenario`` in ``directory`` with ``sim.teleport_to_start: true``
    (each run starts at the path start at rest, as the runs the ROS tests compare with the
    offline mode bit for bit; the shipped scenarios are for physical runs)."""
    data = yaml.safe_load(scenario.read_text())
    data["/**"]["ros__parameters"].setdefault("sim", {})["teleport_to_start"] = True
    path = directory / scenario.name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="session")
def planar2_file(tmp_path_factory) -> Path:
    """The 2-DOF test scenario's params file, teleported (:func:`teleported`)."""
    return teleported(CONFIG_DIR / "planar2_payload.yaml", tmp_path_factory.mktemp("scenario"))


@pytest.fixture
def planar2_shipped_file() -> Path:
    """The 2-DOF test scenario's params file as shipped (physical runs)."""
    return CONFIG_DIR / "planar2_payload.yaml"
