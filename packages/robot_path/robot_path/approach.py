"""The approach move: rest to rest from where the arm is to where the path starts.

A real arm is never teleported: before a learning run the controller must bring it from the
measured state to the path start. The move is a synchronised minimum-jerk blend, every joint on

    q(t) = q0 + (q1 - q0) p(t / T),   p(x) = 10 x^3 - 15 x^4 + 6 x^5,

whose velocity and acceleration vanish at both ends (|p'| <= 15/8, |p''| <= 10 / sqrt(3)). Its
duration T is the shortest for which every joint stays within ``scale`` times its velocity and
acceleration limits, and whose torque by the model's inverse dynamics
``tau = M(q) qdd + C(q, qd) qd + g(q) + friction`` stays within the effort limit with the part
the motion adds, ``tau - tau(q, 0, 0)``, within ``scale`` times it. Holding the arm against
gravity is not the move's choice and does not shrink with a longer move: a pose on the way whose
holding torque alone exceeds the limit is reported as infeasible.

The start check (:func:`at_start`) decides whether a learning run may start from a measured
state: the arm at rest (every ``|qd| <=`` :data:`REST_VELOCITY`) within a tolerance of the path
start; otherwise an approach move brings it there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_path.robot_model import RobotModel
from robot_path.time_law import SampledTrajectory

PEAK_VELOCITY = 15.0 / 8.0          # max |p'(x)|
PEAK_ACCELERATION = 10.0 / np.sqrt(3.0)  # max |p''(x)|
#: A measured position this far beyond a position limit (rad; an overshoot of a violent run)
#: starts the move at the limit, the controller bridging the rest from the measured state;
#: farther is an error.
OVERSHOOT = 0.1
#: Joint distances below this (rad) need no move.
STILL = 1e-9
#: A joint is at rest when its measured speed is at most this, rad/s.
REST_VELOCITY = 0.02


class ApproachError(ValueError):
    """No approach move within the scaled limits (the reason names the joint)."""


@dataclass(frozen=True)
class ApproachMove:
    """A rest-to-rest move: ``samples`` every ``dt`` s (effort = full inverse dynamics, N m),
    ``duration`` s, and the largest |effort| / limit along it."""

    samples: SampledTrajectory
    duration: float
    max_torque_ratio: float


def at_rest(qd: np.ndarray) -> bool:
    """Whether every joint's measured velocity ``qd`` (rad/s) is within :data:`REST_VELOCITY`."""
    qd = np.asarray(qd, float).ravel()
    return bool(np.isfinite(qd).all() and (np.abs(qd) <= REST_VELOCITY).all())


def at_start(q: np.ndarray, qd: np.ndarray, q_start: np.ndarray, tolerance: float,
             joint_names: tuple[str, ...] | None = None) -> tuple[bool, str]:
    """Whether a run may start from the measured position ``q`` (rad) and velocity ``qd``
    (rad/s): at rest (:func:`at_rest`) and every joint within ``tolerance`` rad of ``q_start``.
    Returns ``(ok, reason)``; the reason ('' when ok) names the first joint that fails
    (``joint_names``, else its index)."""
    q, qd = np.asarray(q, float).ravel(), np.asarray(qd, float).ravel()
    q_start = np.asarray(q_start, float).ravel()
    if not q.shape == qd.shape == q_start.shape:
        return False, (f"the measured state has {q.size} positions and {qd.size} velocities "
                       f"for {q_start.size} joints")

    def name(j: int) -> str:
        return f"'{joint_names[j]}'" if joint_names is not None else str(j)

    bad = np.flatnonzero(~(np.isfinite(q) & np.isfinite(qd)))
    if bad.size:
        return False, f"the measured state of joint {name(int(bad[0]))} is not finite"
    fast = np.abs(qd) - REST_VELOCITY
    if (fast > 0).any():
        j = int(np.argmax(fast))
        return False, (f"joint {name(j)} moves at {qd[j]:.3g} rad/s (at rest: |qd| <= "
                       f"{REST_VELOCITY:g} rad/s)")
    off = np.abs(q - q_start) - tolerance
    if (off > 0).any():
        j = int(np.argmax(off))
        return False, (f"joint {name(j)} is {q[j] - q_start[j]:+.4f} rad from the path start "
                       f"(tolerance {tolerance:g} rad)")
    return True, ""


def blend(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk blend ``p``, ``p'``, ``p''`` at normalised times ``x`` in [0, 1]."""
    x = np.clip(np.asarray(x, float), 0.0, 1.0)
    p = x ** 3 * (10 - 15 * x + 6 * x ** 2)
    dp = 30 * x ** 2 * (1 - x) ** 2
    ddp = 60 * x * (1 - x) * (1 - 2 * x)
    return p, dp, ddp


def _sample(q0: np.ndarray, q1: np.ndarray, duration: float, dt: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    steps = max(1, int(np.ceil(duration / dt - 1e-9)))
    t = np.linspace(0.0, duration, steps + 1)
    p, dp, ddp = blend(t / duration)
    d = (q1 - q0)[None, :]
    return t, q0 + p[:, None] * d, dp[:, None] * d / duration, ddp[:, None] * d / duration ** 2


def plan_approach(robot: RobotModel, q_from: np.ndarray, q_to: np.ndarray, dt: float,
                  scale: float = 0.5, min_duration: float = 0.2,
                  growth: float = 1.1, max_tries: int = 60) -> ApproachMove:
    """The shortest minimum-jerk move from ``q_from`` to ``q_to`` (rad, model joint order)
    within ``scale`` (0, 1] of the limits (module docstring), sampled every ``dt`` s, lasting at
    least ``min_duration`` s; each try that exceeds the effort bound is ``growth`` times longer.

    Raises ApproachError for positions outside the limits, a bad scale, or a move whose effort
    cannot be brought within the bound (e.g. gravity alone exceeds the limit).
    """
    lim = robot.limits
    q0 = np.asarray(q_from, float).ravel()
    q1 = np.asarray(q_to, float).ravel()
    names = robot.joint_names
    for what, q in (("measured", q0), ("target", q1)):
        if q.shape != (len(names),):
            raise ApproachError(f"approach {what} position has {q.size} values, expected "
                                f"{len(names)} for joints {list(names)}")
        if not np.isfinite(q).all():
            raise ApproachError(f"approach {what} position is not finite: {q.tolist()}")
        margin = OVERSHOOT if what == "measured" else 1e-9
        out = np.flatnonzero((q < lim.lower - margin) | (q > lim.upper + margin))
        if out.size:
            j = out[0]
            raise ApproachError(f"approach {what} position of joint '{names[j]}' = {q[j]:.4f} "
                                f"rad is outside its limits [{lim.lower[j]:.4f}, "
                                f"{lim.upper[j]:.4f}]")
    q0 = np.clip(q0, lim.lower, lim.upper)  # an overshoot: the move starts at the limit
    if not 0 < scale <= 1:
        raise ApproachError(f"approach scale must be in (0, 1], got {scale}")
    if not dt > 0:
        raise ApproachError(f"approach sample period must be > 0 s, got {dt}")
    dist = np.abs(q1 - q0)
    duration = max(min_duration,
                   float(np.max(PEAK_VELOCITY * dist / (scale * lim.velocity))),
                   float(np.max(np.sqrt(PEAK_ACCELERATION * dist / (scale * lim.acceleration)))))
    for _ in range(max_tries):
        t, q, qd, qdd = _sample(q0, q1, duration, dt)
        tau = robot.inverse_dynamics(q, qd, qdd)
        static = robot.inverse_dynamics(q, np.zeros_like(qd), np.zeros_like(qdd))
        held = np.abs(static) / lim.effort[None, :]
        if (held > 1).any():
            k, j = np.unravel_index(int(np.argmax(held)), held.shape)
            raise ApproachError(f"holding joint '{names[j]}' on the approach takes "
                                f"{abs(static[k, j]):.1f} N m, more than its "
                                f"{lim.effort[j]:g} N m limit")
        moving = np.abs(tau - static) / lim.effort[None, :]
        ratio = float(np.max(np.abs(tau) / lim.effort[None, :]))
        if moving.max() <= scale and ratio <= 1:
            samples = SampledTrajectory(t=t, s=t / duration, q=q, qd=qd, qdd=qdd, effort=tau)
            return ApproachMove(samples, duration, ratio)
        duration *= growth
    j = int(np.argmax(np.max(moving, axis=0)))
    raise ApproachError(f"no approach within {scale:g} x the effort limit of joint "
                        f"'{names[j]}' ({moving.max():.2f} x after {max_tries} longer tries)")
