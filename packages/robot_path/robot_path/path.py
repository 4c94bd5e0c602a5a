"""Geometric joint-space path q(s), s in [0, 1], through waypoints.

The path is a C2 cubic spline through the waypoints (natural end conditions) with knots at the
normalized cumulative chord length of the waypoints, so s is close to normalized joint-space arc
length. ``q'(s)`` and ``q''(s)`` are the spline's exact derivatives (rad per unit s).

Path progress is recoverable from positions alone (:meth:`JointPath.progress`): a joint
configuration maps to s by projection onto the path (the learner projects the references), so
data of runs with different durations share one coordinate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from robot_path.cubic_spline import NaturalCubicSpline

if TYPE_CHECKING:
    from scipy.spatial import cKDTree


class PathError(ValueError):
    """Waypoints do not define a usable path."""


class JointPath:
    """C2 cubic-spline joint path through ``waypoints`` of shape ``(K, n)``, rad."""

    def __init__(self, waypoints: np.ndarray, joint_names: tuple[str, ...] | None = None):
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[0] < 2 or wp.shape[1] < 1:
            raise PathError(f"waypoints need shape (K>=2, n>=1), got {wp.shape}")
        if not np.isfinite(wp).all():
            r, c = np.argwhere(~np.isfinite(wp))[0]
            raise PathError(f"waypoint {r} joint {c} is not finite ({wp[r, c]})")
        if joint_names is not None and len(joint_names) != wp.shape[1]:
            raise PathError(f"waypoints have {wp.shape[1]} columns but the robot has "
                            f"{len(joint_names)} joints {list(joint_names)}")
        chord = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        if (chord <= 1e-9).any():
            k = int(np.flatnonzero(chord <= 1e-9)[0])
            raise PathError(f"waypoints {k} and {k + 1} coincide: a path needs distinct waypoints")
        knots = np.concatenate([[0.0], np.cumsum(chord)])
        knots /= knots[-1]
        self.waypoints = wp
        self.knots = knots
        self.joint_names = joint_names
        self._spline = NaturalCubicSpline(knots, wp)
        self._table_s = np.linspace(0.0, 1.0, 4001)
        self._table_q = self._spline(self._table_s)
        self._tree: cKDTree | None = None  # built on first use

    @property
    def dof(self) -> int:
        return self.waypoints.shape[1]

    def q(self, s: np.ndarray | float) -> np.ndarray:
        """Joint positions q(s), rad: shape ``(len(s), n)`` (or ``(n,)`` for scalar s)."""
        return self._spline(np.clip(s, 0.0, 1.0))

    def dq(self, s: np.ndarray | float) -> np.ndarray:
        """First derivative q'(s), rad per unit s."""
        return self._spline(np.clip(s, 0.0, 1.0), 1)

    def ddq(self, s: np.ndarray | float) -> np.ndarray:
        """Second derivative q''(s), rad per unit s^2."""
        return self._spline(np.clip(s, 0.0, 1.0), 2)

    def progress(self, q: np.ndarray, newton_steps: int = 4) -> np.ndarray:
        """Path coordinate s of the points of ``q`` (shape ``(K, n)``) by projection onto the path.

        Nearest point of a dense table (4001 samples, k-d tree) refined by Gauss-Newton on
        ``||q(s) - q||^2``; clipped to [0, 1]. Accurate to ~1e-10 for points on the path.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != self.dof:
            raise PathError(f"configuration has {q.shape[1]} joints, path has {self.dof}")
        if not np.isfinite(q).all():
            raise PathError("configuration contains non-finite values")
        if self._tree is None:  # scipy.spatial on first use: the planner never projects
            from scipy.spatial import cKDTree
            self._tree = cKDTree(self._table_q)
        s = self._table_s[self._tree.query(q)[1]]
        for _ in range(newton_steps):
            qs, d1, d2 = self._spline.orders(s)  # s stays in [0, 1]
            e = qs - q
            grad = np.einsum("kn,kn->k", e, d1)
            hess = np.einsum("kn,kn->k", d1, d1) + np.einsum("kn,kn->k", e, d2)
            step = np.where(hess > 1e-12, grad / np.where(hess > 1e-12, hess, 1.0), 0.0)
            s = np.clip(s - step, 0.0, 1.0)
        return s
