"""Run figures from the joint states and references themselves (external-robot mode).

Against a robot the runner does not simulate there is no simulator's run report: the figures of
run k (tracking error, torque ratio, saturation: :func:`robot_path.run_metrics.run_metrics`) come
from the joint states the robot published and the reference of k, as the recorder records them.
The samples of a run are cut by the learner's own rules (:mod:`ilc_learner.run_assembly`), the
model's joints taken by name in the model's order with the effort in N m
(:class:`robot_path.joint_selection.JointSelection`, ``robot.effort_scale``). The torque ratio is
then the applied torque over the limit (a robot reports no commanded torque), and a sample is
saturated when it reaches the limit.

Approach moves (``header.frame_id`` ``ilc_approach=<k>``) are no runs. The newest reference of an
iteration counts: a retry or a repeat after a refusal replaces the try before, and the learner
learns the newest.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np
from ilc_learner.learner import RunRejected
from ilc_learner.run_assembly import JointSample, assemble_run, samples_since, select_run_samples
from ilc_ros_common.run_identity import tagged_approach, tagged_iteration
from robot_path.joint_selection import JointSelection
from robot_path.reference import JointReference
from robot_path.run_metrics import run_metrics

#: Name of the runner's per-run status (the collector's source of the run figures in external
#: mode, where the simulator's ``robot_sim: run`` report does not exist).
RECORDED_RUN_STATUS = "ilc_experiment: recorded run"


class RecordedRunFigures:
    """Joint states and references in; the figures of an iteration's run out.

    Args:
        joint_names: the model's joints, in its order.
        effort_limit: N m per joint.
        dt: the controller period, s (tolerance of the run window's ends).
        effort_scale: ``robot.effort_scale`` (N m per published effort unit).
        buffer_seconds: s of joint states kept (at the joint-state rate estimated as 1 / ``dt``).
    """

    def __init__(self, joint_names: Sequence[str], effort_limit: np.ndarray, dt: float,
                 effort_scale=1.0, buffer_seconds: float = 120.0) -> None:
        self.selection = JointSelection(tuple(joint_names), effort_scale)
        self.effort_limit = np.asarray(effort_limit, float)
        self.dt = float(dt)
        self.buffer: deque[JointSample] = deque(maxlen=max(100, int(buffer_seconds / dt)))
        #: iteration -> (reference, start s) of its newest try
        self.references: dict[int, tuple[JointReference, float]] = {}
        self.approaches = 0  #: approach moves seen

    def joint_state(self, stamp: float, names: Sequence[str], position, velocity,
                    effort) -> None:
        """One joint-state message: stamp s, arrays in the message's joint order (rad, rad/s,
        published effort units). Raises ``JointSelectionError`` for a message that lacks a model
        joint."""
        if self.buffer and stamp < self.buffer[-1][0]:  # the clock went back: a restarted robot
            while self.buffer and self.buffer[-1][0] >= stamp:
                self.buffer.pop()
        sel = self.selection
        self.buffer.append((float(stamp), sel.select(names, position), sel.select(names, velocity),
                            sel.effort(names, effort) if len(effort) else
                            np.full(len(sel.joint_names), np.nan)))

    def reference(self, reference: JointReference, start: float, frame_id: str) -> None:
        """A reference on the trajectory topic: start s (``header.stamp``), its tag."""
        if tagged_approach(frame_id) is not None:
            self.approaches += 1
            return
        k = tagged_iteration(frame_id)
        if k is not None:
            self.references[k] = (reference, float(start))

    def run_end(self, iteration: int) -> float | None:
        """Stamp (s) the run of ``iteration``'s newest reference ends at; None if none came."""
        got = self.references.get(iteration)
        return None if got is None else got[1] + got[0].duration

    def newest_stamp(self) -> float:
        """Stamp of the newest joint state, s (-inf before any)."""
        return self.buffer[-1][0] if self.buffer else -np.inf

    def latest_position(self) -> np.ndarray | None:
        """The newest measured position, rad, model order (None before any joint state)."""
        return np.asarray(self.buffer[-1][1], float) if self.buffer else None

    def complete(self, iteration: int) -> bool:
        """True once joint states reach the end of ``iteration``'s run."""
        end = self.run_end(iteration)
        return end is not None and self.newest_stamp() >= end - 0.5 * self.dt

    def figures(self, iteration: int) -> dict[str, float]:
        """``rms_tracking_error_rad``, ``max_tracking_error_rad``, ``max_torque_ratio``,
        ``saturated_fraction`` (and ``duration_s``, ``samples``) of ``iteration``'s newest run;
        NaN figures when its reference or its joint states are missing."""
        nan = float("nan")
        got = self.references.get(iteration)
        empty = {"rms_tracking_error_rad": nan, "max_tracking_error_rad": nan,
                 "max_torque_ratio": nan, "saturated_fraction": nan, "samples": 0.0}
        if got is None:
            return {"duration_s": nan, **empty}
        ref, start = got
        try:
            rows = select_run_samples(samples_since(self.buffer, start - self.dt), start,
                                      ref.duration, 0.0, self.dt)
            run = assemble_run(rows, self.selection.joint_names, start, ref.duration)
        except RunRejected:
            return {"duration_s": ref.duration, **empty}
        out = run_metrics(run, ref, self.effort_limit)
        out["samples"] = float(len(rows))
        return out
