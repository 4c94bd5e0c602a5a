"""Independent check of a planned motion against every limit, densely along the path.

The time law is evaluated at ``density`` times the grid resolution *in s*, and the torque is
recomputed there with pinocchio's ``rnea`` (+ friction as the planner samples it, + alpha), so
violations between the grid points the solver saw are caught.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from robot_path.path import JointPath
from robot_path.path_correction import PathCorrection
from robot_path.robot_model import RobotModel
from robot_path.smooth_time_law import SmoothTimeLaw, feed_forward_coulomb_sign
from robot_path.time_law import SampledTrajectory, TimeLaw


@dataclass(frozen=True)
class LimitRatios:
    """Largest |value| / limit over the dense samples and joints (1.0 = exactly at the limit)."""

    torque: float
    velocity: float
    acceleration: float
    worst_torque_joint: str
    worst_torque_s: float


def dense_limit_ratios(robot: RobotModel, path: JointPath, law: TimeLaw | SmoothTimeLaw,
                       correction: PathCorrection | None = None, density: int = 10) -> LimitRatios:
    """Ratios of the motion ``law`` along ``path`` sampled at ``density`` x the grid in s."""
    N = law.s.size - 1
    s = np.linspace(0.0, 1.0, density * N + 1)
    b, a = law.state_at(s)
    sd = np.sqrt(b)
    q, dq, ddq = path.q(s), path.dq(s), path.ddq(s)
    qd = dq * sd[:, None]
    qdd = dq * a[:, None] + ddq * b[:, None]
    tau = robot.inverse_dynamics(q, qd, qdd, feed_forward_coulomb_sign(law, path, s))
    if correction is not None:
        tau = tau + correction.at(s)
    lim = robot.limits
    tr = np.abs(tau) / lim.effort
    i, j = np.unravel_index(np.argmax(tr), tr.shape)
    acc = np.abs(qdd) / lim.acceleration if np.isfinite(lim.acceleration).any() else np.zeros(1)
    return LimitRatios(
        torque=float(tr.max()),
        velocity=float((np.abs(qd) / lim.velocity).max()),
        acceleration=float(np.max(acc)),
        worst_torque_joint=robot.joint_names[j],
        worst_torque_s=float(s[i]),
    )


@dataclass(frozen=True)
class RateRatio:
    """Largest |d tau / dt| / limit between consecutive samples, where and of which joint."""

    ratio: float
    joint: str
    t: float
    max_step: float  # largest |tau_(i+1) - tau_i| over samples and joints, N m


def torque_rate_ratio(trajectory: SampledTrajectory, limit: np.ndarray,
                      joint_names: tuple[str, ...]) -> RateRatio:
    """Finite-difference torque rate of the feed-forward ``effort`` against ``limit`` (N m/s per
    joint, inf = none), including the step from rest before the first and after the last sample
    (the hold torque at rest is the first/last sample's, since sd = sdd = 0 there)."""
    tau = trajectory.effort
    step = np.abs(np.diff(tau, axis=0))
    rate = step / np.diff(trajectory.t)[:, None]
    r = rate / np.asarray(limit, float)[None, :]
    i, j = np.unravel_index(np.argmax(r), r.shape)
    return RateRatio(float(r[i, j]), joint_names[j], float(trajectory.t[i]),
                     float(step.max()))
