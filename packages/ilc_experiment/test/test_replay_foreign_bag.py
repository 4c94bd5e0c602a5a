"""A bag written by another tool, without QoS metadata, still drives the learner (issue 12 item 6c).

The live runs of one ``ilc-experiment --mode ros`` (fixture ``recorded_experiment``) are copied
with ``rosbags`` into a rosbag2 directory (MCAP storage) whose connections carry no
``offered_qos_profiles``, as many tools write them. Replayed by :class:`BagPlayer` into a fresh
:class:`LearnerNode` on domain 72, run 0 with the project's QoS (applied because the bag has
none: the reference transient local) and run 1 with a ``--qos-profile-overrides-path`` file that
makes the reference volatile (accepted by the learner's open subscription), they give the live
corrections to 1e-9.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
from ilc_learner.learner_node import LearnerNode
from ilc_recording.bag_io import BagReader
from ilc_recording.bag_qos import parse_qos_overrides
from ilc_recording.replay import BagPlayer
from ilc_ros_common.correction_msg import msg_to_model_correction
from ilc_ros_common.topics import JOINT_STATES_TOPIC, TRAJECTORY_TOPIC
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore

DOMAIN_ID = 76
TRAJ = "/" + TRAJECTORY_TOPIC
JS = "/" + JOINT_STATES_TOPIC
TYPES = {TRAJ: "trajectory_msgs/msg/JointTrajectory", JS: "sensor_msgs/msg/JointState"}
VOLATILE_REFERENCE = f"""{TRAJ}:
  reliability: reliable
  durability: volatile
  history: keep_last
  depth: 1
"""


def foreign_copy(src, dst) -> None:
    """``src``'s reference and joint states as a rosbags-written rosbag2 directory, no QoS."""
    store = get_typestore(Stores.ROS2_JAZZY)
    with BagReader(src) as bag, RosbagsWriter(dst, version=9,
                                              storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, TYPES[t], typestore=store) for t in TYPES}
        for raw in bag.raw_messages([TRAJ, JS]):
            w.write(conns[raw.topic], raw.log_time_ns, bytes(raw.data))


def recorded_correction(path):
    with BagReader(path) as bag:
        (corr,) = [m.message for m in bag.messages(["/ilc/model_correction"])]
    return msg_to_model_correction(corr).alpha


def test_foreign_bag_without_qos_gives_the_live_alpha(make_ros, recorded_experiment, tmp_path):
    exp = recorded_experiment
    ros = make_ros(params_file=exp.scenario_file)
    learner = ros.add(LearnerNode(context=ros.context))
    overrides = parse_qos_overrides(VOLATILE_REFERENCE)
    for i in range(2):
        src = exp.bag_dir / f"run_{i:03d}.mcap"
        dst = tmp_path / f"foreign_{i}"
        foreign_copy(src, dst)
        with BagReader(dst) as bag:
            assert bag.topics[TRAJ].qos == () and bag.topics[JS].qos == ()  # none recorded
        player = ros.add(BagPlayer(dst, rate=10.0, context=ros.context, node_name=f"p{i}",
                                   qos_overrides=overrides if i == 1 else None))
        durability = player.offered_qos[TRAJ].durability
        assert durability == ("volatile" if i == 1 else "transient_local"), durability
        assert player.wait_for_subscribers(10.0)
        time.sleep(0.3)
        player.play()
        assert player.wait(30.0) and player.error is None
        assert ros.wait_for(lambda i=i: learner.previous is not None
                            and learner.previous.iteration == i, 15.0), f"no alpha for run {i}"
        ros.remove(player)
        live = recorded_correction(src)
        assert np.abs(live.alpha).max() > 0.1
        np.testing.assert_allclose(learner.previous.alpha, live.alpha, rtol=0.0, atol=1e-9)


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
