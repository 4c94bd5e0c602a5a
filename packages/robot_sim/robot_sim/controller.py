"""Joint controller of the simulator: PD on the measured state plus feed-forward, then saturation.

The law is the JointTrajectoryController's with a PD (no integral term) and effort feed-forward:
``tau_cmd = tau_ff + kp * (q_r - q_m) + kd * (qd_r - qd_m)``, applied as
``tau = clip(tau_cmd, -effort_limit, effort_limit)`` (the datasheet torque limit). A drive's own
position servo (``ki`` given) adds an integral term ``ki * sum(e dt)``, as position-controlled
drives do to hold a pose under a load their model does not know; it integrates only while the
command is not saturated, and its torque stays within :data:`INTEGRAL_SHARE` of the limit
(anti-windup). Units: rad, rad/s, N m; ``kp`` N m/rad, ``kd`` N m s/rad, ``ki`` N m/(rad s).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

#: The integral term's torque stays within this share of the effort limit.
INTEGRAL_SHARE = 1.0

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


def control_law(gains: ControllerGains, limit: np.ndarray, ki: np.ndarray | None = None,
                dt: float = 0.0) -> StepLaw:
    """The law of one controller step on Python floats.

    ``law(tau_ff, q_r, qd_r, q_m, qd_m)`` takes the ``n`` feed-forward torques (N m), reference
    and measured positions (rad) and velocities (rad/s), as any iterables of floats (the plant
    passes its measured state as a lazy ``map``), and gives ``(tau_cmd, tau)``: the
    commanded torque ``tau_ff + kp (q_r - q_m) + kd (qd_r - qd_m)`` and its saturation to
    ``[-limit, limit]`` (``limit`` ``(n,)`` N m, as the gains; NaN stays NaN). Floats, not
    numpy: the plant runs it once per controller step, where each numpy call on a 6-vector
    costs more than its arithmetic. With ``ki`` ``(n,)`` and the period ``dt`` (s) the law
    keeps the integral of the error (module docstring); ``law.reset()`` clears it.
    """
    kp, kd = gains.kp, gains.kd
    hi = np.asarray(limit, dtype=float)
    if hi.shape != kp.shape:
        raise ControllerError(f"{kp.size} gains but {hi.size} torque limits")
    if ki is not None:
        return _integrating_law(kp, kd, np.asarray(ki, float), hi, float(dt))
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


def _integrating_law(kp: np.ndarray, kd: np.ndarray, ki: np.ndarray, hi: np.ndarray,
                     dt: float) -> StepLaw:
    """:func:`control_law` with the integral term of a drive's position servo."""
    if ki.shape != kp.shape or not (np.isfinite(ki).all() and (ki >= 0).all()):
        raise ControllerError(f"integral gains must be {kp.size} finite values >= 0, got {ki}")
    if not dt > 0:
        raise ControllerError(f"the integral term needs the controller period > 0 s, got {dt}")
    joints = tuple(zip(kp.tolist(), kd.tolist(), (ki * dt).tolist(), (-hi).tolist(),
                       hi.tolist(), (INTEGRAL_SHARE * hi).tolist()))
    state = [0.0] * kp.size  # integral torque per joint, N m

    def law(tau_ff: Iterable[float], q_r: Iterable[float], qd_r: Iterable[float],
            q_m: Iterable[float], qd_m: Iterable[float]) -> tuple[list[float], list[float]]:
        cmd, tau = [], []
        for j, (ff, r, rd, q, qd, (p, d, idt, lo, hi_j, cap)) in enumerate(
                zip(tau_ff, q_r, qd_r, q_m, qd_m, joints)):
            e = r - q
            u = ff + p * e + d * (rd - qd) + state[j]
            if lo < u < hi_j:  # anti-windup: no integration while saturated
                i = state[j] + idt * e
                state[j] = -cap if i < -cap else cap if i > cap else i
            cmd.append(u)
            tau.append(lo if u < lo else hi_j if u > hi_j else u)
        return cmd, tau

    def reset() -> None:
        state[:] = [0.0] * len(state)

    law.reset = reset  # type: ignore[attr-defined]
    return law


def saturated_rows(tau_cmd: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``(K,)`` bool: rows of ``tau_cmd`` ``(K, n)`` where any joint exceeds its limit."""
    return (np.abs(tau_cmd) > limit).any(axis=-1)
