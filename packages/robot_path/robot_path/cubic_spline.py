"""Natural cubic spline through points, with its first two derivatives (numpy only).

Through ``(x_i, y_i)``, ``i = 0 .. K-1`` (``x`` strictly increasing, ``y`` of shape ``(K, n)``),
the C2 piecewise cubic with zero second derivative at both ends. On ``[x_i, x_(i+1)]``, with
``h_i = x_(i+1) - x_i``, ``t = x - x_i`` and the second derivatives ``m_i`` at the points::

    y(x) = y_i + b_i t + m_i t^2 / 2 + (m_(i+1) - m_i) t^3 / (6 h_i)
    b_i  = (y_(i+1) - y_i) / h_i - h_i (2 m_i + m_(i+1)) / 6

and ``m`` solves the tridiagonal system of C2 continuity, ``m_0 = m_(K-1) = 0``::

    h_(i-1) m_(i-1) + 2 (h_(i-1) + h_i) m_i + h_i m_(i+1)
        = 6 ((y_(i+1) - y_i) / h_i - (y_i - y_(i-1)) / h_(i-1)),   i = 1 .. K-2.

It is the spline of ``scipy.interpolate.CubicSpline(x, y, bc_type="natural", axis=0)``: equal
to 1e-13 relative for well-spaced knots (the tests), and closer to the exact spline than scipy's
for knots 1e-5 apart. It lives here because importing ``scipy.interpolate`` costs about 0.4 s of
every node process's start-up, for a handful of waypoints. Points are evaluated piece by piece
in sorted order (unsorted ones are sorted first), as ``[1, t, t^2, t^3]`` times the piece's
coefficients, which allocates nothing of the points' size per coefficient: value and both
derivatives at 3000 points take 0.14 ms, against 0.33 ms for scipy's three evaluations.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


class NaturalCubicSpline:
    """The natural cubic spline through ``x`` ``(K,)`` (strictly increasing, K >= 2) and ``y``
    ``(K, n)``; evaluated anywhere (outside ``[x_0, x_(K-1)]`` the end pieces extend)."""

    def __init__(self, x: ArrayLike, y: ArrayLike) -> None:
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
        self.dim = y.shape[1]
        # per piece: y = c0 + c1 t + c2 t^2 + c3 t^3 with t = x - x_i, each c ``(K-1, n)``
        c0, c1, c2, c3 = (y[:-1], slope - h[:, None] * (2.0 * m[:-1] + m[1:]) / 6.0, 0.5 * m[:-1],
                          np.diff(m, axis=0) / (6.0 * h[:, None]))
        #: derivative order -> per piece the coefficients of 1, t, t^2, ... ``(K-1, 4-nu, n)``
        self._coef = (np.stack([c0, c1, c2, c3], axis=1),
                      np.stack([c1, 2.0 * c2, 3.0 * c3], axis=1),
                      np.stack([2.0 * c2, 6.0 * c3], axis=1))

    def __call__(self, s: ArrayLike, nu: int = 0) -> np.ndarray:
        """Derivative ``nu`` (0, 1 or 2) at ``s``: shape ``s.shape + (n,)``."""
        if nu not in (0, 1, 2):
            raise ValueError(f"derivative order must be 0, 1 or 2, got {nu}")
        return self._evaluate(s, (nu,))[0]

    def orders(self, s: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, first and second derivative at ``s``, each ``s.shape + (n,)`` (one search for
        all three)."""
        return self._evaluate(s, (0, 1, 2))

    def _evaluate(self, s: ArrayLike, orders: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        outs = tuple(np.empty((flat.size, self.dim)) for _ in orders)
        if flat.size > 1 and not (flat[1:] >= flat[:-1]).all():  # evaluated in sorted order
            order = np.argsort(flat, kind="stable")  # NaN last: the last piece gives NaN
            done = tuple(np.empty_like(o) for o in outs)
            self._sorted(flat[order], orders, done)
            for out, d in zip(outs, done):
                out[order] = d
        else:
            self._sorted(flat, orders, outs)
        return tuple(o.reshape((*s.shape, self.dim)) for o in outs)

    def _sorted(self, s: np.ndarray, orders: tuple[int, ...],
                outs: tuple[np.ndarray, ...]) -> None:
        """Sorted points ``s`` ``(M,)`` into ``outs`` ``(M, n)``: piece j takes the points from
        x_j on (the first and the last piece extend beyond the ends)."""
        ends = [0, *np.searchsorted(s, self.x[1:-1], side="left").tolist(), s.size]
        for j in range(self.x.size - 1):
            a, b = ends[j], ends[j + 1]
            if a < b:
                self._piece(j, s[a:b], orders, [o[a:b] for o in outs])

    def _piece(self, j: int, s: np.ndarray, orders: tuple[int, ...],
               outs: list[np.ndarray]) -> None:
        """Piece ``j`` at its points ``s`` (sorted, in it) into ``outs``: the powers of t times
        the piece's coefficients, one small matrix product per order."""
        t = s - self.x[j]
        powers = np.empty((s.size, 4))
        powers[:, 0] = 1.0
        powers[:, 1] = t
        np.multiply(t, t, out=powers[:, 2])
        np.multiply(powers[:, 2], t, out=powers[:, 3])
        for o, nu in zip(outs, orders):
            np.matmul(powers[:, :4 - nu], self._coef[nu][j], out=o)
