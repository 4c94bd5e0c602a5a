"""Fixture of the ilc_experiment tests: one recorded ROS experiment (the ROS harness comes from
the ``ilc_ros_common.testing`` plugin).

``recorded_experiment`` runs ``ilc-experiment --mode ros`` once per session (planar2, 2
iterations, with the oracle, domain 73) for the replay and report tests.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from ilc_experiment.scenario import resolve_scenario

EXPERIMENT_DOMAIN_ID = 73
EXPERIMENT_SCENARIO = "planar2_payload"
EXPERIMENT_ITERATIONS = 2


@dataclass(frozen=True)
class RecordedExperiment:
    """Output of one ``ilc-experiment --mode ros`` run."""

    out_dir: Path
    scenario_file: Path
    summary: dict
    output: str

    @property
    def bag_dir(self) -> Path:
        return self.out_dir / "bags"


def teleporting_scenario(name: str, directory: Path) -> Path:
    """A copy of the shipped scenario ``name`` in ``directory`` whose runs teleport to the path
    start (``sim.teleport_to_start: true``)."""
    scenario = directory / f"{name}_teleporting.yaml"
    scenario.write_text(resolve_scenario(name).read_text().replace(
        "    sim:\n", "    sim:\n      teleport_to_start: true\n", 1))
    assert "teleport_to_start: true" in scenario.read_text()
    return scenario


@pytest.fixture(scope="session")
def teleporting():
    """:func:`teleporting_scenario`, for test modules."""
    return teleporting_scenario


@pytest.fixture(scope="session")
def recorded_experiment(tmp_path_factory, ros_environment) -> RecordedExperiment:
    """planar2 scenario, 2 iterations, oracle on, recorded by the runner's RunRecorder. The runs
    teleport to the path start (``sim.teleport_to_start``): each run file then holds exactly
    its run, which the replay and report tests compare with the live figures. (With physical
    runs an approach's motion can be routed into the previous run's file: the recorder may
    take the approach's joint states before its reference.)"""
    out = tmp_path_factory.mktemp("experiment")
    scenario = teleporting_scenario(EXPERIMENT_SCENARIO, out.parent)
    cmd = [sys.executable, "-m", "ilc_experiment.experiment", "--mode", "ros", "--scenario",
           str(scenario), "--iterations", str(EXPERIMENT_ITERATIONS), "--out", str(out),
           "--domain-id", str(EXPERIMENT_DOMAIN_ID)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240,
                          env=dict(os.environ, ROS_DOMAIN_ID=str(EXPERIMENT_DOMAIN_ID)))
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["iterations"]) == EXPERIMENT_ITERATIONS, output
    return RecordedExperiment(out, scenario, summary, output)
