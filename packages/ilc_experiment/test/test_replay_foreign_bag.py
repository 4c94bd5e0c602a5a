"""A bag written by another tool, without QoS metadata, still reaches every subscriber.

The live runs of one ``ilc-experiment --mode ros`` (fixture ``recorded_experiment``) are copied
with ``rosbags`` into a rosbag2 directory (MCAP storage) whose connections carry no
``offered_qos_profiles``, as many tools write them. Replayed by :class:`BagPlayer` into a fresh
:class:`LearnerNode` and a fresh :class:`RunRecorder` at once, run 0 with the project's QoS
(applied because the bag has none: the reference transient local) and run 1 with a
``--qos-profile-overrides-path`` file that makes the reference volatile (accepted by the open
subscriptions), every run reaches both: the learner gives the live corrections to 1e-9, the
recorder a complete file per run. The player waits for both nodes by name first
(``--wait-for-nodes``); 20 trials in a row pass.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ilc_experiment.scenario import resolve_scenario
from ilc_learner.learner_node import LearnerNode
from ilc_recording.bag_io import BagReader, complete_runs
from ilc_recording.bag_qos import parse_qos_overrides
from ilc_recording.recorder import RunRecorder
from ilc_recording.replay import BagPlayer
from ilc_ros_common.correction_msg import msg_to_model_correction
from ilc_ros_common.topics import JOINT_STATES_TOPIC, TRAJECTORY_TOPIC
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore

DOMAIN_ID = 76
EXPERIMENT_DOMAIN_ID = 65
EXPERIMENT_SCENARIO = "planar2_payload"
#: Trials in a row that must all deliver every run to both subscribers.
TRIALS = 20
#: The subscribers every run must reach.
NODES = ("ilc_learner", "run_recorder")
TRAJ = "/" + TRAJECTORY_TOPIC
JS = "/" + JOINT_STATES_TOPIC
TYPES = {TRAJ: "trajectory_msgs/msg/JointTrajectory", JS: "sensor_msgs/msg/JointState"}
VOLATILE_REFERENCE = f"""{TRAJ}:
  reliability: reliable
  durability: volatile
  history: keep_last
  depth: 1
"""


def foreign_copy(srcs, dst) -> None:
    """The references and joint states of the files ``srcs`` (one, or the tries of one
    iteration: an approach move's and the run's) as a rosbags-written rosbag2 directory in
    log-time order, no QoS."""
    store = get_typestore(Stores.ROS2_JAZZY)
    srcs = [srcs] if not isinstance(srcs, list) else srcs
    messages = []
    for src in srcs:
        with BagReader(src) as bag:
            messages += list(bag.raw_messages([TRAJ, JS]))
    messages.sort(key=lambda m: m.log_time_ns)
    with RosbagsWriter(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, TYPES[t], typestore=store) for t in TYPES}
        for raw in messages:
            w.write(conns[raw.topic], raw.log_time_ns, bytes(raw.data))


def recorded_correction(path):
    with BagReader(path) as bag:
        (corr,) = [m.message for m in bag.messages(["/ilc/model_correction"])]
    return msg_to_model_correction(corr).alpha


def _joint_states(path) -> int:
    with BagReader(path) as bag:
        return sum(1 for _ in bag.raw_messages([JS]))


@pytest.fixture(scope="module")
def three_runs(tmp_path_factory, ros_environment, teleporting) -> Path:
    """The bags of a 3-iteration experiment (domain 65): runs 0 and 1 are whole (the last run's
    file can end with the experiment)."""
    out = tmp_path_factory.mktemp("three_runs")
    scenario = teleporting(EXPERIMENT_SCENARIO, out.parent)  # one run per file
    cmd = [sys.executable, "-m", "ilc_experiment.experiment", "--mode", "ros", "--scenario",
           str(scenario), "--iterations", "3", "--out", str(out), "--no-oracle",
           "--no-video", "--domain-id", str(EXPERIMENT_DOMAIN_ID)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240,
                          env=dict(os.environ, ROS_DOMAIN_ID=str(EXPERIMENT_DOMAIN_ID)))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / "bags"


def test_foreign_bag_reaches_a_learner_and_a_recorder_20_times_in_a_row(make_ros, three_runs,
                                                                      tmp_path):
    """Each trial: a fresh learner and a fresh recorder subscribe at once; the player waits for
    both (two subscriber nodes per topic, by name), then plays run 0 (reference transient
    local) and run 1 (made volatile: it reaches only the subscribers matched when it goes
    out). Every run reaches both: the learner gives the live alpha, the recorder a complete
    file with the reference and every joint state."""
    ros = make_ros(params_file=resolve_scenario(EXPERIMENT_SCENARIO))
    overrides = parse_qos_overrides(VOLATILE_REFERENCE)
    foreign, live = [], []
    runs = complete_runs(three_runs)  # the file of each iteration's learned try
    for i in range(2):
        src = three_runs / runs[i][-1]
        foreign.append(tmp_path / f"foreign_{i}")
        foreign_copy(sorted(three_runs.glob(f"run_{i:03d}*.mcap")), foreign[-1])
        with BagReader(foreign[-1]) as bag:
            assert bag.topics[TRAJ].qos == () and bag.topics[JS].qos == ()  # none recorded
        live.append(recorded_correction(src))
        assert np.abs(live[-1].alpha).max() > 0.1
    sent = sum(_joint_states(f) for f in foreign)
    for trial in range(TRIALS):
        learner = ros.add(LearnerNode(context=ros.context))
        out = tmp_path / f"recorded_{trial:02d}"
        finished = []
        recorder = ros.add(RunRecorder(out, context=ros.context, grace=0.3,
                                       on_run_finished=lambda p, m, f=finished: f.append(m)))
        for i, bag in enumerate(foreign):
            player = ros.add(BagPlayer(bag, rate=10.0, context=ros.context,
                                       node_name=f"p{trial}_{i}",
                                       qos_overrides=overrides if i == 1 else None))
            durability = player.offered_qos[TRAJ].durability
            assert durability == ("volatile" if i == 1 else "transient_local"), durability
            # --wait-for-subscribers 2 --wait-for-nodes ilc_learner,run_recorder
            assert player.wait_for_subscribers(15.0, count=2, nodes=NODES), (
                trial, player.missing_subscribers(2, NODES))
            player.play()
            assert player.wait(30.0) and player.error is None
            assert ros.wait_for(lambda i=i, lr=learner: lr.previous is not None
                                and lr.previous.iteration == i, 15.0), (
                f"trial {trial}: no alpha for run {i}")
            ros.remove(player)
            np.testing.assert_allclose(learner.previous.alpha, live[i].alpha, rtol=0.0,
                                       atol=1e-9)
        assert ros.wait_for(lambda f=finished: sorted(m["iteration"] for m in f
                                                      if m["complete"] == "true") == ["0", "1"],
                            10.0), f"trial {trial}: {finished}"
        ros.remove(recorder)  # finishes what is still open
        ros.remove(learner)
        files = sorted(out.glob("*.mcap"))  # an approach move's file too (run_001 before run_001_1)
        assert sum(_joint_states(f) for f in files) == sent, (trial, [f.name for f in files])
        assert sorted(complete_runs(out)) == [0, 1], trial


def test_qos_overrides_file_is_checked(tmp_path):
    q = parse_qos_overrides(VOLATILE_REFERENCE)[TRAJ]
    assert (q.reliability, q.durability, q.history, q.depth) == ("reliable", "volatile",
                                                                 "keep_last", 1)
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{TRAJ}:\n  durability: sometimes\n")
    proc = subprocess.run([sys.executable, "-m", "ilc_recording.replay", str(tmp_path),
                           "--qos-profile-overrides-path", str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr  # one line, no traceback
    assert lines[0].startswith(f"ilc-replay: --qos-profile-overrides-path: {bad}: topic "
                               f"'{TRAJ}': durability 'sometimes' is not one of "), lines[0]
