"""``ilc-experiment --resume DIR``: continue a stopped ROS experiment from its recordings.

The per-iteration records are rebuilt from the recorded ``/diagnostics``
(:func:`ilc_experiment.bag_report.summary_from_bags`); the newest complete run's model
correction becomes the learner's and the planner's state file, the newest recorded joint-state
stamp the simulator's (so its clock goes on instead of starting at 0). The nodes then start from
those files (:mod:`ilc_ros_common.state_file`): the planner plans the iteration after that
correction with it, the learner ties the next alpha to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ilc_recording.bag_io import BagReader
from ilc_ros_common.conversions import seconds_to_time
from ilc_ros_common.state_file import save_state
from ilc_ros_common.topics import CORRECTION_TOPIC, IDENTIFIED_TOPIC, JOINT_STATES_TOPIC
from rosgraph_msgs.msg import Clock

from ilc_experiment.bag_report import run_files, summary_from_bags
from ilc_experiment.summary import IterationRecord


@dataclass
class ResumePoint:
    """Where a resumed experiment goes on: the finished iterations, the iteration of the last
    correction (None: start over), the simulated time reached, s."""

    iterations: list[IterationRecord]
    last_correction: int | None
    sim_time_s: float


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def resume_point(out_dir: Path, state_dir: Path) -> ResumePoint:
    """Read ``out_dir/bags`` and write the nodes' state files into ``state_dir``; raises
    ValueError when there is nothing to resume."""
    bags = Path(out_dir) / "bags"
    files = run_files(bags) if bags.is_dir() else []
    if not files:
        raise ValueError(f"nothing to resume: no run_*.mcap in {bags}")
    records = summary_from_bags(bags).iterations
    newest = None  # (iteration, correction message) of the newest complete run
    identified = {}  # iteration -> identified parameters (hybrid mode)
    sim_time = 0.0
    for path in files:
        with BagReader(path) as bag:
            meta = bag.metadata_record() or {}
            for m in bag.messages([_absolute(JOINT_STATES_TOPIC)]):
                stamp = m.message.header.stamp
                sim_time = max(sim_time, stamp.sec + stamp.nanosec * 1e-9)
            if meta.get("complete") != "true":
                continue
            for m in bag.messages([_absolute(IDENTIFIED_TOPIC)]):
                identified[int(m.message.layout.data_offset)] = m.message
            for m in bag.messages([_absolute(CORRECTION_TOPIC)]):
                k = int(m.message.layout.data_offset)
                if k == int(meta.get("iteration", k)) and (newest is None or k > newest[0]):
                    newest = (k, m.message)
    state_dir.mkdir(parents=True, exist_ok=True)
    for stale in [*state_dir.glob("*.state"), *state_dir.glob("*.state.identified")]:
        stale.unlink()
    if newest is not None:
        save_state(state_dir / "ilc_learner.state", newest[1])
        save_state(state_dir / "topt_planner.state", newest[1])
        if newest[0] in identified:  # what the planner's hybrid mode plans with, beside it
            save_state(state_dir / "topt_planner.state.identified", identified[newest[0]])
        records = [r for r in records if r.iteration <= newest[0]]
    else:
        records = []
    save_state(state_dir / "robot_sim.state", Clock(clock=seconds_to_time(sim_time + 1.0)))
    return ResumePoint(records, None if newest is None else newest[0], sim_time + 1.0)
