"""A joint reference (what a JointTrajectory carries) as arrays, and its validation.

The checks follow the JointTrajectoryController contract (docs/architecture.md): the expected joint
names, consistent array sizes, finite values, strictly increasing ``time_from_start``, the last
point at rest and positions inside the joint limits.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import numpy as np

from robot_path.finite import joint_array_problem
from robot_path.limits import JointLimits
from robot_path.stamps import from_ns, to_ns


class ReferenceError(ValueError):
    """A reference violates the controller contract; the message says which rule and where."""


@dataclass(frozen=True)
class JointReference:
    """Reference points: ``t`` ``(K,)`` s from start; joint arrays ``(K, n)`` or ``None``.

    positions rad, velocities rad/s, accelerations rad/s^2, effort = feed-forward torque N m.
    """

    joint_names: tuple[str, ...]
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    _: KW_ONLY
    effort: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    @classmethod
    def from_samples(cls, joint_names: tuple[str, ...], samples) -> JointReference:
        """Reference from a :class:`robot_path.time_law.SampledTrajectory` (effort =
        feed-forward), its times in whole nanoseconds as a message's ``time_from_start`` holds
        them (:mod:`robot_path.stamps`): the offline loop runs the reference the nodes get."""
        return cls(tuple(joint_names), from_ns(to_ns(samples.t)), samples.q, samples.qd,
                   samples.qdd, effort=samples.effort)


def joint_names_problem(names, expected, whose: str, what: str = "") -> str:
    """'' if ``names`` equal ``expected``, else what is wrong: the order or the names themselves.

    ``whose`` names the side of ``expected`` ("the controller's"), ``what`` prefixes the message.
    """
    if tuple(names) == tuple(expected):
        return ""
    lead = f"{what} " if what else ""
    if sorted(names) == sorted(expected):
        return f"{lead}joint order {list(names)} differs from {whose} {list(expected)}"
    return f"{lead}joint names {list(names)} do not match {whose} {list(expected)}"


def validate_reference(
    ref: JointReference,
    expected_names: tuple[str, ...],
    limits: JointLimits | None = None,
    rest_tolerance: float = 1e-6,
    position_tolerance: float = 1e-9,
) -> None:
    """Raise :class:`ReferenceError` naming the first violated rule; return None if valid."""
    problem = joint_names_problem(ref.joint_names, expected_names, "the controller's")
    if problem:
        raise ReferenceError(problem)
    k = ref.t.size
    if k == 0:
        raise ReferenceError("trajectory has no points")
    for name in ("positions", "velocities", "accelerations", "effort"):
        arr = getattr(ref, name)
        if arr is None:
            if name == "positions":
                raise ReferenceError("trajectory points have no positions")
            continue
        problem = joint_array_problem(arr, k, expected_names, lambda p: f"point {p}")
        if problem is not None:
            raise ReferenceError(f"{name} {problem}")
    if not np.isfinite(ref.t).all():
        raise ReferenceError("time_from_start is not finite")
    if ref.t[0] < 0:
        raise ReferenceError(f"time_from_start of point 0 is negative ({ref.t[0]} s)")
    dt = np.diff(ref.t)
    if (dt <= 0).any():
        p = int(np.flatnonzero(dt <= 0)[0])
        raise ReferenceError(
            f"time_from_start not strictly increasing at point {p + 1} "
            f"({ref.t[p]:.6f} s -> {ref.t[p + 1]:.6f} s)"
        )
    if ref.velocities is not None:
        v_end = np.abs(ref.velocities[-1])
        if (v_end > rest_tolerance).any():
            j = int(np.argmax(v_end))
            raise ReferenceError(f"last point is not at rest: joint '{expected_names[j]}' velocity "
                                 f"{ref.velocities[-1, j]:.3g} rad/s")
    if limits is not None:
        lo = ref.positions < limits.lower - position_tolerance
        hi = ref.positions > limits.upper + position_tolerance
        if (lo | hi).any():
            p, j = np.argwhere(lo | hi)[0]
            raise ReferenceError(
                f"position of point {p} joint '{expected_names[j]}' = {ref.positions[p, j]:.4f} "
                f"rad is outside the limits [{limits.lower[j]:.4f}, {limits.upper[j]:.4f}]"
            )
