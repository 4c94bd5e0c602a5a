"""Whether a run ran: the check before a run is learned from.

A real controller keeps publishing joint states when it aborts a trajectory on a tolerance, holds
position, or never starts it; learning from such a run would teach the model a hold. A run is
accepted only if, over the reference's window [0, duration] s:

* the joint states cover it (the last sample within one sample period of its end);
* the arm left the start: it moved at least ``MOVED_FRACTION`` of the reference's own largest
  joint excursion (when the reference moves at all);
* it followed: the tracking error |q_r(t) - q_m(t)| never exceeds ``max_tracking_error`` rad
  (0 disables this test), which also catches a hold or a stop part-way;
* it arrived: at the end the measured position is within ``max_tracking_error`` of the
  reference's last point (when that test is on).

The reason names the joint, the time and the size, in rad and s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_path.jtc_interpolation import interpolate_reference
from robot_path.measured_run import MeasuredRun
from robot_path.reference import JointReference

#: The arm must move at least this share of the reference's largest joint excursion.
MOVED_FRACTION = 0.1
#: A reference whose joints all move less than this (rad) is a hold: "left the start" is moot.
STILL_REFERENCE = 1e-3


@dataclass(frozen=True)
class RunVerdict:
    """``accepted``, else the ``reason``; ``max_tracking_error`` (rad) over the window."""

    accepted: bool
    reason: str
    max_tracking_error: float


def check_run(run: MeasuredRun, ref: JointReference, max_tracking_error: float) -> RunVerdict:
    """The verdict on ``run`` against ``ref`` (joints in the same order; times since the
    reference's start, s)."""
    names = ref.joint_names
    inside = (run.t >= ref.t[0] - 1e-12) & (run.t <= ref.duration + 1e-9)
    if not inside.any():
        return RunVerdict(False, "no joint states within the reference's "
                                 f"{ref.duration:.3f} s", float("nan"))
    t = run.t[inside]
    q_m = run.q_m[inside]
    q_r, _, _ = interpolate_reference(ref.t, ref.positions, ref.velocities, ref.accelerations, t)
    err = np.abs(q_r - q_m)
    worst = float(err.max())
    period = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    last = float(run.t[-1])  # a jittered stamp of the end may fall just after it
    if last < ref.duration - max(period, 1e-9) - 1e-9:
        return RunVerdict(False, f"joint states end at {last:.3f} s, before the reference's "
                                 f"end at {ref.duration:.3f} s (the run stopped)", worst)
    excursion = np.abs(ref.positions - ref.positions[0]).max(axis=0)
    moved = np.abs(q_m - q_m[0]).max(axis=0)
    j = int(np.argmax(excursion))
    if excursion[j] > STILL_REFERENCE and moved[j] < MOVED_FRACTION * excursion[j]:
        return RunVerdict(False, f"the arm never left the start: joint '{names[j]}' moved "
                                 f"{moved[j]:.4f} rad of the reference's {excursion[j]:.4f} rad",
                          worst)
    if max_tracking_error > 0:
        if worst > max_tracking_error:
            k, j = np.unravel_index(int(np.argmax(err)), err.shape)
            return RunVerdict(False, f"the arm lagged the reference by {err[k, j]:.4f} rad on "
                                     f"joint '{names[j]}' at {t[k]:.3f} s (limit "
                                     f"{max_tracking_error:g} rad)", worst)
        end = np.abs(q_m[-1] - ref.positions[-1])
        j = int(np.argmax(end))
        if end[j] > max_tracking_error:
            return RunVerdict(False, f"the arm stopped {end[j]:.4f} rad short of the "
                                     f"reference's end on joint '{names[j]}' (limit "
                                     f"{max_tracking_error:g} rad)", worst)
    return RunVerdict(True, "", worst)
