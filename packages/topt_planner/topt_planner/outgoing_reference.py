"""What the planner puts on the wire: a plan or an approach move as the reference a controller gets.

Feed-forward (``planner.feedforward``), per point:

* ``full``: the plan's effort, the inverse dynamics of the model planned with (+ alpha), N m;
* ``without_gravity``: that minus g(q) of the same model (a drive that adds gravity itself);
* ``none``: no effort field at all (a position interface rejects one).

Size (``planner.reference_rate_hz``): 0 keeps every sample (one per controller period); a rate
r > 0 keeps every ``round(1 / (r * period))``-th sample and the last one (the end, at rest), each
with its positions, velocities and accelerations, for a controller that interpolates between
points (quintic, as the JointTrajectoryController does).

An approach move (:func:`approach_reference`) is shaped the same way and must meet the controller
contract on the model (:func:`robot_path.reference.validate_reference`) and start at the
measured position; otherwise it is refused, never published.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from robot_path.approach import plan_approach
from robot_path.reference import JointReference, ReferenceError, validate_reference
from robot_path.robot_model import RobotModel
from robot_path.time_law import SampledTrajectory

FEEDFORWARD_MODES = ("full", "without_gravity", "none")
#: The start of an approach may differ from the measured position by this much, rad.
START_TOLERANCE = 1e-9


@dataclass(frozen=True)
class OutgoingSettings:
    """How references go out: ``feedforward`` (:data:`FEEDFORWARD_MODES`), ``rate_hz`` (points
    per second, 0 = every sample), ``period`` (controller period, s) and the approach move's
    ``approach_scale`` (fraction of the limits, (0, 1])."""

    feedforward: str = "full"
    rate_hz: float = 0.0
    period: float = 1e-3
    approach_scale: float = 0.8

    def problem(self) -> str:
        """'' if the settings are usable, else what is wrong (naming the parameter)."""
        if self.feedforward not in FEEDFORWARD_MODES:
            return (f"planner.feedforward must be one of {list(FEEDFORWARD_MODES)}, got "
                    f"'{self.feedforward}'")
        if not (np.isfinite(self.rate_hz) and self.rate_hz >= 0):
            return f"planner.reference_rate_hz must be >= 0 (0: every sample), got {self.rate_hz}"
        if not 0 < self.approach_scale <= 1:
            return f"planner.approach_scale must be in (0, 1], got {self.approach_scale}"
        if not self.period > 0:
            return f"the controller period must be > 0 s, got {self.period}"
        return ""


def kept_samples(count: int, period: float, rate_hz: float) -> np.ndarray:
    """Indices of the ``count`` samples (every ``period`` s) kept at ``rate_hz`` (0: all); the
    last sample always."""
    step = 1 if rate_hz <= 0 else max(1, round(1.0 / (rate_hz * period)))
    keep = np.arange(0, count, step)
    return keep if keep[-1] == count - 1 else np.append(keep, count - 1)


def outgoing_reference(trajectory: SampledTrajectory, model: RobotModel,
                       settings: OutgoingSettings) -> JointReference:
    """The reference of ``trajectory`` (planned on ``model``) as it is published."""
    ref = JointReference.from_samples(model.joint_names, trajectory)
    keep = kept_samples(ref.t.size, settings.period, settings.rate_hz)
    if keep.size < ref.t.size:
        ref = JointReference(ref.joint_names, ref.t[keep], ref.positions[keep],
                             ref.velocities[keep], ref.accelerations[keep],
                             effort=ref.effort[keep])
    if settings.feedforward == "none":
        return replace(ref, effort=None)
    if settings.feedforward == "without_gravity":
        zero = np.zeros_like(ref.positions)
        return replace(ref, effort=ref.effort - model.rnea(ref.positions, zero, zero))
    return ref


def approach_reference(model: RobotModel, q_from: np.ndarray, q_to: np.ndarray,
                       settings: OutgoingSettings) -> JointReference:
    """The approach move from the measured ``q_from`` to the path start ``q_to`` (rad) as it is
    published, checked on ``model``. Raises ``robot_path.approach.ApproachError`` (no move
    within the scaled limits) or ``ReferenceError`` (the move breaks the controller contract)."""
    move = plan_approach(model, q_from, q_to, settings.period, settings.approach_scale)
    ref = outgoing_reference(move.samples, model, settings)
    validate_reference(ref, model.joint_names, model.limits)
    start = np.clip(np.asarray(q_from, float), model.limits.lower, model.limits.upper)
    gap = np.abs(ref.positions[0] - start)  # from the limit after an overshoot (OVERSHOOT)
    if (gap > START_TOLERANCE).any():
        j = int(np.argmax(gap))
        raise ReferenceError(f"approach move starts {gap[j]:.3g} rad away from the measured "
                             f"position of joint '{model.joint_names[j]}'")
    return ref
