"""``ilc-experiment --resume DIR``: continue a stopped ROS experiment from its recordings.

The per-iteration records are rebuilt from the recorded ``/diagnostics``
(:func:`ilc_experiment.bag_report.summary_from_bags`); the newest complete run's learning step
(alpha and, in hybrid mode, the identification; either recording form,
:func:`ilc_experiment.bag_report.recorded_corrections`) becomes the ``correction``
entry of the planner's and the learner's state file, the newest recorded joint-state stamp the
simulator's clock (so it goes on instead of starting at 0). The learner's file keeps its other
entries (its normal equations in hybrid mode). The nodes then start from those files
(:mod:`ilc_ros_common.state_file`): the planner plans the iteration after that step with it, the
learner ties the next alpha to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from builtin_interfaces.msg import Time
from ilc_recording.bag_io import BagReader
from ilc_ros_common.correction_msg import model_correction_to_msg
from ilc_ros_common.state_file import CORRECTION_ENTRY, save_state, save_states, update_states
from ilc_ros_common.topics import JOINT_STATES_TOPIC
from robot_path.stamps import from_ns, ns_from_sec_nanosec, sec_nanosec
from rosgraph_msgs.msg import Clock

from ilc_experiment.bag_report import (
    RecordedCorrection,
    recorded_corrections,
    run_files,
    summary_from_bags,
)
from ilc_experiment.summary import IterationRecord

LEARNER_STATE = "ilc_learner.state"
PLANNER_STATE = "topt_planner.state"
SIM_STATE = "robot_sim.state"
#: The simulator's clock resumes this long after the newest recorded joint state, s.
CLOCK_MARGIN_NS = 1_000_000_000


@dataclass
class ResumePoint:
    """Where a resumed experiment goes on: the finished iterations, the iteration of the last
    correction (None: start over), the simulated time reached, s."""

    iterations: list[IterationRecord]
    last_correction: int | None
    sim_time_s: float


def resume_point(out_dir: Path, state_dir: Path) -> ResumePoint:
    """Read ``out_dir/bags`` and write the nodes' state files into ``state_dir``; raises
    ValueError when there is nothing to resume."""
    bags = Path(out_dir) / "bags"
    files = run_files(bags) if bags.is_dir() else []
    if not files:
        raise ValueError(f"nothing to resume: no run_*.mcap in {bags}")
    records = summary_from_bags(bags).iterations
    newest: RecordedCorrection | None = None  # the newest complete run's learning step
    sim_ns = 0
    for path in files:
        with BagReader(path) as bag:
            meta = bag.metadata_record() or {}
            for m in bag.messages(["/" + JOINT_STATES_TOPIC]):
                stamp = m.message.header.stamp
                sim_ns = max(sim_ns, int(ns_from_sec_nanosec(stamp.sec, stamp.nanosec)))
            if meta.get("complete") != "true":
                continue
            for rec in recorded_corrections(bag):
                k = rec.correction.iteration
                if k == int(meta.get("iteration", k)) and (
                        newest is None or k > newest.correction.iteration):
                    newest = rec
    state_dir.mkdir(parents=True, exist_ok=True)
    sim_ns += CLOCK_MARGIN_NS
    if newest is not None:
        msg = model_correction_to_msg(newest.correction, newest.stamp_s)
        save_states(state_dir / PLANNER_STATE, {CORRECTION_ENTRY: msg})
        update_states(state_dir / LEARNER_STATE, {CORRECTION_ENTRY: msg})
        records = [r for r in records if r.iteration <= newest.correction.iteration]
    else:
        for stale in (PLANNER_STATE, LEARNER_STATE):
            (state_dir / stale).unlink(missing_ok=True)
        records = []
    sec, nanosec = sec_nanosec(sim_ns)
    save_state(state_dir / SIM_STATE, Clock(clock=Time(sec=int(sec), nanosec=int(nanosec))))
    return ResumePoint(records, None if newest is None else newest.correction.iteration,
                       float(from_ns(sim_ns)))
