"""Natural cubic spline through points, with its first two derivatives (numpy only).

Through ``(x_i, y_i)``, ``i = 0 .. K-1`` (``x`` strictly increasing, ``y`` of shape ``(K, n)``),
the C2 piecewise cubic with zero second derivative at both ends. On ``[x_i, x_(i+1)]``, with
``h_i = x_(i+1) - x_i``, ``t = x - x_i`` and the second derivatives ``m_i`` at the points::

    y(x) = y_i + b_i t + m_i t^2 / 2 + (m_(i+1) - m_i) t^3 / (6 h_i)
    b_i  = (y_(i+1) - y_i) / h_i - h_i (2 m_i + m_(i+1)) / 6

and ``m`` solves the tridiagonal system of C2 continuity, ``m_0 = m_(K-1) = 0``::

    h_(i-1) m_(i-1) + 2 (h_(i-1) + h_i) m_i + h_i m_(i+1)
        = 6 ((y_(i+1) - y_i) / h_i - (y_i - y_(i-1)) / h_(i-1)),   i = 1 .. K-2.

It is the spline of ``scipy.interpolate.CubicSpline(x, y, bc_type="natural", axis=0)`` (equal
to rounding, checked by the tests). It lives here because importing ``scipy.interpolate`` took
0.4 s of every node process's start-up, for a handful of waypoints.
"""

from __future__ import annotations

import numpy as np


class NaturalCubicSpline:
    """The natural cubic spline through ``x`` ``(K,)`` (strictly increasing, K >= 2) and ``y``
    ``(K, n)``; evaluated anywhere (outside ``[x_0, x_(K-1)]`` the end pieces extend)."""

    def __init__(self, x: np.ndarray, y: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.size < 2 or y.ndim != 2 or y.shape[0] != x.size:
            raise ValueError(f"need x (K>=2,) and y (K, n), got {x.shape} and {y.shape}")
        h = np.diff(x)
        if not (np.isfinite(x).all() and (h > 0).all()):
            raise ValueError("spline abscissae must be finite and strictly increasing")
        k = x.size
        slope = np.diff(y, axis=0) / h[:, None]
        m = np.zeros_like(y)
        if k > 2:
            a = np.zeros((k - 2, k - 2))
            i = np.arange(k - 2)
            a[i, i] = 2.0 * (h[:-1] + h[1:])
            a[i[1:], i[:-1]] = h[1:-1]
            a[i[:-1], i[1:]] = h[1:-1]
            m[1:-1] = np.linalg.solve(a, 6.0 * np.diff(slope, axis=0))
        self.x = x
        #: per piece ``(K-1, n)``: y = c0 + c1 t + c2 t^2 + c3 t^3, t = x - x_i
        self._c = (y[:-1], slope - h[:, None] * (2.0 * m[:-1] + m[1:]) / 6.0, 0.5 * m[:-1],
                   np.diff(m, axis=0) / (6.0 * h[:, None]))

    def _piece(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(self.x, s, side="right") - 1, 0, self.x.size - 2)
        return i, s - self.x[i]

    def __call__(self, s: np.ndarray | float, nu: int = 0) -> np.ndarray:
        """Derivative ``nu`` (0, 1 or 2) at ``s``: shape ``s.shape + (n,)``."""
        s = np.asarray(s, dtype=float)
        i, t = self._piece(s)
        t = t[..., None]
        c0, c1, c2, c3 = (c[i] for c in self._c)
        if nu == 0:
            return c0 + t * (c1 + t * (c2 + t * c3))
        if nu == 1:
            return c1 + t * (2.0 * c2 + t * (3.0 * c3))
        if nu == 2:
            return 2.0 * c2 + t * (6.0 * c3)
        raise ValueError(f"derivative order must be 0, 1 or 2, got {nu}")
