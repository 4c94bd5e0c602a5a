"""``ilc-experiment --resume DIR`` (issue 12 item 3): a stopped experiment goes on from its
recordings.

planar2 (hybrid mode) with ``learner.gamma2`` = 0.5 (each alpha depends on the previous one) runs
1 iteration and stops; ``--resume`` with ``--iterations 3`` continues it to 3 in the same
directory. The resumed iterations must equal an uninterrupted run's (the offline mode, same seeds)
bit for bit, identified parameters included: the planner planned iteration 1 with the recorded
alpha_0 and identification, the learner tied alpha_1 to it and went on from its normal
equations, and the simulator's clock went on. Every run is recorded as complete exactly once.
Nothing to resume is one line on stderr and exit code 2.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml
from ilc_experiment.bag_report import run_file
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import load_scenario, resolve_scenario
from ilc_recording.bag_io import BagReader

DOMAIN_ID = 97
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")


def experiment(out: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN_ID),
               ROS_LOG_DIR=str(out.parent / "ros_log"), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "ilc_experiment.experiment", "--mode", "ros",
                           "--domain-id", str(DOMAIN_ID), "--no-oracle", *args],
                          capture_output=True, text=True, timeout=240, env=env)


def test_resume_continues_a_stopped_experiment_from_its_recordings(tmp_path):
    data = yaml.safe_load(resolve_scenario("planar2_payload").read_text())
    data["/**"]["ros__parameters"]["learner"]["gamma2"] = 0.5
    data["/**"]["ros__parameters"]["sim"]["teleport_to_start"] = True  # compared bit for bit
    # hybrid mode (the scenario's): the learner goes on from the normal equations it kept in
    # DIR/state, the planner from the recorded identification
    assert data["/**"]["ros__parameters"]["learner"]["mode"] == "hybrid"
    scenario = tmp_path / "planar2_gamma2.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    uninterrupted = run_offline(load_scenario(str(scenario)), 3, with_oracle=False)

    out = tmp_path / "exp"
    first = experiment(out, "--scenario", str(scenario), "--iterations", "1", "--out", str(out))
    assert first.returncode == 0, first.stdout + first.stderr
    resumed = experiment(out, "--scenario", str(scenario), "--iterations", "3",
                         "--resume", str(out))
    text = resumed.stdout + resumed.stderr
    assert resumed.returncode == 0, text
    assert "resuming " in resumed.stdout and "planning after iteration 0" in resumed.stdout, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "iteration limit (3) reached", text
    assert [r["iteration"] for r in summary["iterations"]] == [0, 1, 2], text
    for rec, ref in zip(summary["iterations"], uninterrupted.summary.iterations):
        for key in FIGURES:
            assert rec[key] == getattr(ref, key), (rec["iteration"], key, text)
        assert ref.identified and rec["identified"] == ref.identified, (
            rec["iteration"], rec["identified"], text)
    for k in range(3):
        path = run_file(out / "bags", k)
        with BagReader(path) as bag:
            assert (bag.metadata_record() or {}).get("complete") == "true", (k, path)
    complete = []
    for path in sorted((out / "bags").glob("*.mcap")):
        with BagReader(path) as bag:
            meta = bag.metadata_record() or {}
        if meta.get("complete") == "true":
            complete.append(int(meta["iteration"]))
    assert sorted(complete) == [0, 1, 2], complete


def test_resume_without_recordings_is_a_usage_error(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    proc = experiment(empty, "--scenario", "planar2_payload", "--resume", str(empty))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip() == f"ilc-experiment: nothing to resume: no run_*.mcap in " \
                                  f"{empty / 'bags'}", proc.stderr
