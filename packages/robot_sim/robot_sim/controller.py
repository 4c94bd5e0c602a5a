"""Joint controller of the simulator: PD on the measured state plus feed-forward, then saturation.

The law is the JointTrajectoryController's with a PD (no integral term) and effort feed-forward:
``tau_cmd = tau_ff + kp * (q_r - q_m) + kd * (qd_r - qd_m)``, applied as
``tau = clip(tau_cmd, -effort_limit, effort_limit)`` (the datasheet torque limit). Units: rad,
rad/s, N m; ``kp`` N m/rad, ``kd`` N m s/rad.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

#: ``law(tau_ff, q_r, qd_r, q_m, qd_m) -> (tau_cmd, tau)`` of :func:`control_law`
StepLaw = Callable[..., tuple[list[float], list[float]]]


class ControllerError(ValueError):
    """Controller gains or limits are malformed."""


@dataclass(frozen=True)
class ControllerGains:
    """Per-joint PD gains: ``kp`` ``(n,)`` N m/rad, ``kd`` ``(n,)`` N m s/rad, both >= 0."""

    kp: np.ndarray
    kd: np.ndarray

    def __post_init__(self) -> None:
        for key in ("kp", "kd"):
            arr = np.atleast_1d(np.asarray(getattr(self, key), dtype=float))
            if arr.ndim != 1:
                raise ControllerError(f"gain {key} must be a vector, got shape {arr.shape}")
            bad = np.flatnonzero(~(np.isfinite(arr) & (arr >= 0)))
            if bad.size:
                raise ControllerError(f"gain {key}[{bad[0]}] must be finite and >= 0, got "
                                      f"{arr[bad[0]]}")
            object.__setattr__(self, key, arr)
        if self.kp.shape != self.kd.shape:
            raise ControllerError(f"kp has {self.kp.size} entries but kd has {self.kd.size}")

    @property
    def dof(self) -> int:
        return self.kp.size

    @classmethod
    def uniform(cls, n: int, kp: float, kd: float) -> ControllerGains:
        """The same gains on all ``n`` joints."""
        return cls(np.full(n, float(kp)), np.full(n, float(kd)))


def control_law(gains: ControllerGains, limit: np.ndarray) -> StepLaw:
    """The law of one controller step on Python floats.

    ``law(tau_ff, q_r, qd_r, q_m, qd_m)`` takes the ``n`` feed-forward torques (N m), reference
    and measured positions (rad) and velocities (rad/s), as any iterables of floats (the plant
    passes its measured state as a lazy ``map``), and gives ``(tau_cmd, tau)``: the
    commanded torque ``tau_ff + kp (q_r - q_m) + kd (qd_r - qd_m)`` and its saturation to
    ``[-limit, limit]`` (``limit`` ``(n,)`` N m, as the gains; NaN stays NaN). Floats, not
    numpy: the plant runs it once per controller step, where each numpy call on a 6-vector
    costs more than its arithmetic.
    """
    kp, kd = gains.kp, gains.kd
    hi = np.asarray(limit, dtype=float)
    if hi.shape != kp.shape:
        raise ControllerError(f"{kp.size} gains but {hi.size} torque limits")
    joints = tuple(zip(kp.tolist(), kd.tolist(), (-hi).tolist(), hi.tolist()))

    def law(tau_ff: Iterable[float], q_r: Iterable[float], qd_r: Iterable[float],
            q_m: Iterable[float], qd_m: Iterable[float]) -> tuple[list[float], list[float]]:
        cmd, tau = [], []  # one loop with appends: faster than two comprehensions here
        for ff, r, rd, q, qd, (p, d, lo, hi) in zip(tau_ff, q_r, qd_r, q_m, qd_m, joints):
            u = ff + p * (r - q) + d * (rd - qd)
            cmd.append(u)
            tau.append(lo if u < lo else hi if u > hi else u)
        return cmd, tau
    return law


def saturated_rows(tau_cmd: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``(K,)`` bool: rows of ``tau_cmd`` ``(K, n)`` where any joint exceeds its limit."""
    return (np.abs(tau_cmd) > limit).any(axis=-1)
