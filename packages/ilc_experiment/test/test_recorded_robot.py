"""Every run file carries the robot for a 3D viewer (fixture ``recorded_experiment``: a real
``ilc-experiment --mode ros`` of the 2-DOF scenario, recorded by the runner's RunRecorder).

Read with ``rosbags`` alone (not the project's reader): ``/robot_description`` is the URDF,
transient local; ``/tf_static`` and ``/tf`` are ``tf2_msgs/TFMessage``; every link's pose,
chained from them with :func:`robot_path.link_frames.chain_poses`, equals pinocchio's forward
kinematics of the recorded joint state with the same stamp to 1e-9, at most
``recording.tf_rate_hz`` (50) times per second of stamps; the reference's ghost stands at the
reference's first point until it starts; ``/ilc/tool_path`` ends at the tool's pose at the
reference's last point.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from ilc_experiment.scenario import load_scenario
from ilc_recording.bag_io import complete_runs
from ilc_recording.robot_channels import ROBOT_TOPICS
from ilc_recording.robot_view import REFERENCE_PREFIX
from robot_path.link_frames import LinkFrames, LinkTransform, chain_poses
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

TF_RATE_HZ = 50.0  # recording.tf_rate_hz's default


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _link_transforms(msg) -> list[LinkTransform]:
    out = []
    for t in msg.transforms:
        p, r = t.transform.translation, t.transform.rotation
        out.append(LinkTransform(t.header.frame_id, t.child_frame_id, np.array([p.x, p.y, p.z]),
                                 np.array([r.x, r.y, r.z, r.w])))
    return out


def _read(path) -> tuple[dict, dict[str, list]]:
    """Connections by topic and the deserialized messages by topic as (log time, message)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    got: dict[str, list] = {}
    with Reader(path) as bag:
        conns = {c.topic: c for c in bag.connections}
        for c, t, raw in bag.messages():
            if c.msgtype.startswith("ilc_interfaces/"):
                continue  # the project's own type: not in rosbags' store
            got.setdefault(c.topic, []).append((t, store.deserialize_cdr(raw, c.msgtype)))
    return conns, got


def _max_error(poses: dict[str, pin.SE3], expected: dict[str, pin.SE3], prefix: str = ""
               ) -> float:
    return max(np.abs(poses[prefix + link].homogeneous - pose.homogeneous).max()
               for link, pose in expected.items())


def test_run_files_carry_the_robot_and_its_ghost(recorded_experiment):
    exp = recorded_experiment
    robot = load_scenario(str(exp.scenario_file)).robot
    frames = LinkFrames(robot)
    for path in sorted(exp.bag_dir.glob("*.mcap")):  # every file, a repeated run's too
        with Reader(path) as bag:
            assert set(ROBOT_TOPICS) <= {c.topic for c in bag.connections}, path.name
    runs = complete_runs(exp.bag_dir)
    assert sorted(runs) == [0, 1]
    for path in (exp.bag_dir / names[-1] for names in runs.values()):
        conns, got = _read(path)
        assert conns["/robot_description"].msgtype == "std_msgs/msg/String"
        (offer,) = conns["/robot_description"].ext.offered_qos_profiles
        assert offer.durability.name == "TRANSIENT_LOCAL"
        assert conns["/tf"].msgtype == conns["/tf_static"].msgtype == "tf2_msgs/msg/TFMessage"

        (_, description), = got["/robot_description"]
        first_log_time = min(t for msgs in got.values() for t, _ in msgs)
        assert got["/robot_description"][0][0] == first_log_time  # first in the file
        urdf = description.data
        for link in frames.link_names:
            assert f'<link name="{link}">' in urdf, link
        assert pin.buildModelFromXML(urdf).nq == len(frames.joint_names)

        states = {_stamp_ns(m.header): m for _, m in got["/joint_states"]}
        ref_msg = got["/joint_trajectory_controller/joint_trajectory"][-1][1]  # the run's
        ref_start = _stamp_ns(ref_msg.header)
        pick = [list(ref_msg.joint_names).index(n) for n in frames.joint_names]
        ghost_start = frames.world_poses(np.array(ref_msg.points[0].positions)[pick])
        static = [t for _, m in got["/tf_static"] for t in _link_transforms(m)]
        updates = [m for _, m in got["/tf"]]
        stamps = [_stamp_ns(m.transforms[0].header) for m in updates]
        assert len(updates) >= 20, f"{path.name}: only {len(updates)} /tf messages"
        assert min(np.diff(stamps)) >= round(1e9 / TF_RATE_HZ), "more than 50 /tf per second"
        span = (max(states) - min(states)) * 1e-9
        assert len(updates) <= span * TF_RATE_HZ + 1
        assert len(updates) >= span * TF_RATE_HZ * 0.9  # joint states come at 50 Hz or more

        links = set(frames.link_names) - {frames.root}
        ghost_held = 0
        for update, stamp in zip(updates, stamps, strict=True):
            assert {t.header.frame_id for t in update.transforms} <= (
                set(frames.link_names) | {REFERENCE_PREFIX + n for n in frames.link_names})
            assert all(_stamp_ns(t.header) == stamp for t in update.transforms)
            js = states[stamp]  # a pose for a recorded joint state of that stamp
            q = np.array([js.position[list(js.name).index(n)] for n in frames.joint_names])
            poses = chain_poses(static + _link_transforms(update), frames.root)
            assert links <= set(poses), f"links without a pose: {links - set(poses)}"
            err = _max_error(poses, frames.world_poses(q))
            assert err < 1e-9, f"{path.name} at {stamp} ns: {err:.3g} from forward kinematics"
            ghost = any(t.child_frame_id.startswith(REFERENCE_PREFIX)
                        for t in update.transforms)
            if ghost and stamp <= ref_start:
                err = _max_error(poses, ghost_start, REFERENCE_PREFIX)
                assert err < 1e-9, f"ghost before the start: {err:.3g} from the first point"
                ghost_held += 1
        assert ghost_held > 0  # the run's file holds the idle time before its reference starts
        (_, path_msg), = got["/ilc/tool_path"]  # the reference's tool path, ends at its end
        end = frames.world_poses(np.array(ref_msg.points[-1].positions)[pick])["tool0"]
        last = path_msg.poses[-1].pose.position
        assert np.abs(np.array([last.x, last.y, last.z]) - end.translation).max() < 1e-9
        final = chain_poses(static + _link_transforms(updates[-1]), frames.root)
        assert {REFERENCE_PREFIX + n for n in frames.link_names} <= set(final)  # the ghost
