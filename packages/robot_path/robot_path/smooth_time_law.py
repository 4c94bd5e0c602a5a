"""Time law with continuous path acceleration: the law of torque-rate-limited plans.

The Verscheure law (:class:`robot_path.time_law.TimeLaw`) holds sdd constant on every interval,
so sdd, and with it the feed-forward torque, jumps at every grid point. This law keeps the same
grid and ``b_k = sd^2(s_k)`` (1/s^2) but puts the path acceleration ``a_k = sdd(s_k)`` (1/s^2) on
the *nodes*, with a_0 = a_N = 0 (rest to rest without a torque step):

* interior interval k (1 <= k <= N-2): a is linear in s, so b = sd^2 is quadratic,
  ``b(s_k + x) = b_k + 2 a_k x + kappa x^2`` with ``kappa = (a_(k+1) - a_k) / ds``, and
  ``b_(k+1) = b_k + ds (a_k + a_(k+1))``. In time, ``x'' = a_k + kappa x`` is linear with constant
  coefficients: ``x(tau) = a_k tau^2 C(kappa tau^2) + sqrt(b_k) tau S(kappa tau^2)`` with the entire
  functions ``C(y) = (cosh sqrt(y) - 1) / y`` and ``S(y) = sinh sqrt(y) / sqrt(y)`` (cos/sin for
  y < 0, series near 0);
* first interval: constant jerk from rest, ``s = j tau^3 / 6``, so ``a = a_1 (x / ds)^(1/3)``,
  ``b = b_1 (x / ds)^(4/3)``, ``b_1 = 1.5 ds a_1`` and the interval lasts ``3 ds / sqrt(b_1)``
  (a linear a from a_0 = 0 would take infinitely long); the last interval is its mirror image.

Interval times are found by Newton's method on ``x(tau) = ds`` from the constant-acceleration
guess, so sampling and grid times agree to round-off.

Plans with this law model Coulomb friction with the sign smoothed along the path
(:func:`feed_forward_coulomb_sign`): the exact sign steps at every velocity reversal and at the
start and end of the motion, which the torque-rate limit this law exists for cannot allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_path.path import JointPath
from robot_path.path_dynamics import smoothed_coulomb_sign

_SERIES = 1e-2  # |y| below this: Taylor series of C, S, cosh (error < 1e-16)


def _csc(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``C(y) = (ch - 1) / y``, ``S(y) = sh / sqrt(y)``, ``ch = cosh sqrt(y)`` for real y."""
    y = np.asarray(y, float)
    small = np.abs(y) < _SERIES
    C = 0.5 + y * (1 / 24 + y * (1 / 720 + y * (1 / 40320 + y / 3628800)))
    S = 1.0 + y * (1 / 6 + y * (1 / 120 + y * (1 / 5040 + y / 362880)))
    ch = 1.0 + y * (0.5 + y * (1 / 24 + y * (1 / 720 + y / 40320)))
    big = ~small
    if big.any():
        yb = y[big]
        r = np.sqrt(np.abs(yb))
        pos = yb > 0
        with np.errstate(over="ignore"):
            chb = np.where(pos, np.cosh(r), np.cos(r))
            shb = np.where(pos, np.sinh(r), np.sin(r))
        C[big] = (chb - 1.0) / yb
        S[big] = shb / r
        ch[big] = chb
    return C, S, ch


def _interior(tau, a0, kappa, v0):
    """Displacement, velocity and acceleration at local time tau of ``x'' = a0 + kappa x``."""
    C, S, ch = _csc(kappa * tau * tau)
    x = a0 * tau * tau * C + v0 * tau * S
    v = a0 * tau * S + v0 * ch
    return x, v, a0 + kappa * x


@dataclass(frozen=True)
class SmoothTimeLaw:
    """Continuous-acceleration time law on a path grid (module docstring).

    Attributes:
        s: grid ``(N+1,)``; b: sd^2 at the grid ``(N+1,)`` 1/s^2; a: sdd at the grid ``(N+1,)``
        1/s^2 (a_0 = a_N = 0); t: time at the grid points ``(N+1,)`` s.
    """

    s: np.ndarray
    b: np.ndarray
    a: np.ndarray
    t: np.ndarray

    @classmethod
    def from_nodes(cls, s: np.ndarray, b: np.ndarray, a: np.ndarray) -> SmoothTimeLaw:
        """Law from grid ``s``, node ``b`` and node ``a``. The ends are set to rest; the end
        intervals take their acceleration from b_1 and b_(N-1) (``a = +-2 b / (3 ds)``)."""
        s = np.asarray(s, float)
        b = np.maximum(np.asarray(b, float).copy(), 0.0)
        a = np.asarray(a, float).copy()
        N = s.size - 1
        if N < 3 or b.shape != s.shape or a.shape != s.shape:
            raise ValueError(f"need N >= 3 intervals with b and a at the {s.size} grid points, "
                             f"got {b.shape} and {a.shape}")
        ds = np.diff(s)
        b[0] = b[-1] = 0.0
        a[0] = a[-1] = 0.0
        a[1] = 2.0 * b[1] / (3.0 * ds[0])
        a[N - 1] = -2.0 * b[N - 1] / (3.0 * ds[N - 1])
        if (b[1:-1] <= 0).any():
            k = int(np.flatnonzero(b[1:-1] <= 0)[0]) + 1
            raise ValueError(f"path velocity is zero at interior grid point {k}: infinite time")
        h = np.empty(N)
        h[0] = 3.0 * ds[0] / np.sqrt(b[1])
        h[-1] = 3.0 * ds[-1] / np.sqrt(b[N - 1])
        k = np.arange(1, N - 1)
        v0, a0 = np.sqrt(b[k]), a[k]
        kappa = (a[k + 1] - a0) / ds[k]
        tau = 2.0 * ds[k] / (v0 + np.sqrt(b[k + 1]))
        for _ in range(30):
            x, v, _ = _interior(tau, a0, kappa, v0)
            step = (x - ds[k]) / np.maximum(v, 1e-300)
            tau = tau - step
            if np.all(np.abs(step) <= 1e-15 * tau):
                break
        h[k] = tau
        return cls(s=s, b=b, a=a, t=np.concatenate([[0.0], np.cumsum(h)]))

    @property
    def duration(self) -> float:
        """Total duration, s."""
        return float(self.t[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, sd, sdd)`` at times ``t`` (s), clipped to [0, duration]."""
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        N = self.a.size - 1
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, N - 1)
        tau = t - self.t[k]
        ds = self.s[k + 1] - self.s[k]
        h = self.t[k + 1] - self.t[k]
        s = np.empty_like(t)
        sd = np.empty_like(t)
        sdd = np.empty_like(t)
        first, last = k == 0, k == N - 1
        mid = ~(first | last)
        if mid.any():
            km = k[mid]
            x, v, acc = _interior(tau[mid], self.a[km], (self.a[km + 1] - self.a[km]) / ds[mid],
                                  np.sqrt(self.b[km]))
            s[mid] = self.s[km] + np.clip(x, 0.0, ds[mid])
            sd[mid], sdd[mid] = np.maximum(v, 0.0), acc
        for sel, sign in ((first, 1.0), (last, -1.0)):
            if not sel.any():
                continue
            hh = h[sel]
            j = 6.0 * ds[sel] / hh ** 3
            r = tau[sel] if sign > 0 else hh - tau[sel]  # time from rest
            x = j * r ** 3 / 6.0
            s[sel] = self.s[0] + x if sign > 0 else self.s[-1] - x
            sd[sel] = 0.5 * j * r * r
            sdd[sel] = sign * j * r
        return s, sd, sdd

    def state_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(b, sdd)`` at path points ``s``: b = sd^2 (1/s^2) and sdd (1/s^2)."""
        s = np.asarray(s, float)
        N = self.a.size - 1
        k = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, N - 1)
        ds = self.s[k + 1] - self.s[k]
        lam = np.clip((s - self.s[k]) / ds, 0.0, 1.0)
        a = (1.0 - lam) * self.a[k] + lam * self.a[k + 1]
        b = self.b[k] + ds * ((2.0 * lam - lam * lam) * self.a[k] + lam * lam * self.a[k + 1])
        first, last = k == 0, k == N - 1
        a = np.where(first, self.a[1] * np.cbrt(lam), a)
        b = np.where(first, self.b[1] * lam ** (4.0 / 3.0), b)
        mu = 1.0 - lam
        a = np.where(last, self.a[N - 1] * np.cbrt(mu), a)
        b = np.where(last, self.b[N - 1] * mu ** (4.0 / 3.0), b)
        return np.maximum(b, 0.0), a


def feed_forward_coulomb_sign(law: object, path: JointPath, s: np.ndarray) -> np.ndarray | None:
    """The Coulomb sign of the feed-forward torque along ``law`` at ``s``: the path-smoothed sign
    (:func:`~robot_path.path_dynamics.smoothed_coulomb_sign`) for a :class:`SmoothTimeLaw`
    (torque-rate-limited plans), None (the exact sign of qd) for the Verscheure law."""
    return smoothed_coulomb_sign(path, s) if isinstance(law, SmoothTimeLaw) else None
