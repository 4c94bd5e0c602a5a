"""Time law s(t) of a time-optimal solution and its sampling into a joint trajectory.

A solution on the grid ``s_0 < ... < s_N`` holds ``b_k = sd(s_k)^2`` (1/s^2) and a constant
path acceleration ``a_k = sdd`` (1/s^2) on each interval, with ``b_(k+1) = b_k + 2 a_k ds_k``.
On interval k, with tau = t - t_k:

    sd(tau) = sqrt(b_k) + a_k tau,     s(tau) = s_k + sqrt(b_k) tau + a_k tau^2 / 2,

and the interval lasts ``t_(k+1) - t_k = 2 ds_k / (sqrt(b_k) + sqrt(b_(k+1)))`` (s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_path.path import JointPath


@dataclass(frozen=True)
class TimeLaw:
    """Piecewise-constant-acceleration time law on a path grid.

    Attributes:
        s: grid, shape ``(N+1,)``; b: sd^2 at the grid, ``(N+1,)``; a: sdd per interval, ``(N,)``;
        t: time at the grid points, ``(N+1,)`` s.
    """

    s: np.ndarray
    b: np.ndarray
    a: np.ndarray
    t: np.ndarray

    @classmethod
    def from_profile(cls, s: np.ndarray, b: np.ndarray) -> TimeLaw:
        """Time law from grid ``s`` and ``b = sd^2`` (negative round-off clipped to 0)."""
        s = np.asarray(s, float)
        b = np.maximum(np.asarray(b, float), 0.0)
        ds = np.diff(s)
        a = (b[1:] - b[:-1]) / (2.0 * ds)
        sq = np.sqrt(b)
        denom = sq[:-1] + sq[1:]
        if (denom <= 0).any():
            k = int(np.flatnonzero(denom <= 0)[0])
            raise ValueError(f"path velocity is zero on both ends of interval {k}: infinite time")
        t = np.concatenate([[0.0], np.cumsum(2.0 * ds / denom)])
        return cls(s=s, b=b, a=a, t=t)

    @property
    def duration(self) -> float:
        """Total duration, s."""
        return float(self.t[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, sd, sdd)`` at times ``t`` (s), clipped to [0, duration]."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.a.size - 1)
        tau = t - self.t[k]
        sd0 = np.sqrt(self.b[k])
        a = self.a[k]
        sd = np.maximum(sd0 + a * tau, 0.0)
        s = np.minimum(self.s[k] + sd0 * tau + 0.5 * a * tau * tau, self.s[k + 1])
        return s, sd, a

    def state_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(b, sdd)`` at path points ``s``: b = sd^2 (1/s^2), linear on each interval."""
        s = np.asarray(s, float)
        k = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.a.size - 1)
        a = self.a[k]
        return np.maximum(self.b[k] + 2.0 * a * (s - self.s[k]), 0.0), a


@dataclass(frozen=True, kw_only=True)
class SampledTrajectory:
    """Joint trajectory sampled at times ``t`` (``(K,)`` s); joint arrays ``(K, n)``.

    ``effort`` is the feed-forward torque, N m; ``s`` the path coordinate of each sample.
    """

    t: np.ndarray
    s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    effort: np.ndarray


def sample_path_motion(path: JointPath, law: TimeLaw, dt: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sample the motion along ``path`` every ``dt`` seconds, last sample exactly at the end.

    Returns ``(t, s, q, qd, qdd)`` with qd = q' sd, qdd = q' sdd + q'' sd^2.
    """
    if not dt > 0:
        raise ValueError(f"sample period must be > 0, got {dt}")
    n_steps = int(np.ceil(law.duration / dt - 1e-9))
    t = np.minimum(np.arange(n_steps + 1) * dt, law.duration)
    s, sd, sdd = law.evaluate(t)
    sd[-1] = 0.0
    dq, ddq = path.dq(s), path.ddq(s)
    q = path.q(s)
    qd = dq * sd[:, None]
    qdd = dq * sdd[:, None] + ddq * (sd * sd)[:, None]
    return t, s, q, qd, qdd
