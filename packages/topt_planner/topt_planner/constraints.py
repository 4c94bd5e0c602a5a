"""Constraints of the time-optimal path-tracking problem as per-stage coefficient arrays.

Discretization (Verscheure et al. 2009): grid ``s_0 < ... < s_N``, ``b_k = sd^2(s_k)``, constant
``a_k = sdd`` on interval k, ``b_(k+1) = b_k + 2 a_k ds_k``. Inside interval k, b is linear in s, so
at the point ``s_k + lam ds_k`` (lam in [0, 1]) ``b = b_k + 2 lam ds_k a_k``, and every constraint
evaluated there is linear in ``(b_k, a_k)``::

    lo[k, r] <= P[k, r] a_k + Q[k, r] b_k <= hi[k, r]        r = 1..R     (stage rows)
    0 <= b_k <= b_max[k]                                                   (node bounds)

Where torque and acceleration limits are imposed is chosen by the planner
(``PlannerSettings.interval_tolerance``, see :mod:`topt_planner.planner`); these functions build
rows at any ``lam``:

* at both ends of every interval (lam = 0 and 1, like toppra's "interpolation" scheme): the
  constant a_k then satisfies the limits on both sides of every grid point, and between grid
  points the violation is only O(ds^2); but a constant a_k that meets the limit at both ends is
  O(ds) conservative where the limit changes along s (panda benchmark, N = 2000: 0.0077 % above
  the N = 20000 duration);
* at the midpoints only (lam = 1/2): O(ds^2) in duration but the limits are exceeded by O(ds)
  between the points (same case: 0.57 %);
* the default combines both: midpoint rows at the limit (the planner gives them the averages
  of the interval-end coefficients, an O(ds^2) approximation of the midpoint values) plus end
  rows relaxed by ``interval_tolerance`` (5e-4): 0.0017 % above T* with a dense torque ratio of
  1.0005.

The velocity limit holds at the nodes and at the interval midpoints through node bounds
``b_max`` alone (:func:`node_velocity_bounds`).

Like toppra's constraint classes, each constraint only turns path coefficients and the grid into
these arrays; the solver never sees the robot.

Torque, per joint j (viscous term linearized around ``b_bar`` for SCP)::

    tau = m a + c b + g + alpha + coulomb + viscous sqrt(b)
    sqrt(b) ~= sqrt(b_bar) / 2 + b / (2 sqrt(b_bar))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from robot_path.path_dynamics import PathCoefficients

B_CAP = 1e8  # upper bound on sd^2 where no constraint bounds it (1/s^2)


@dataclass(frozen=True)
class StageRows:
    """Stage rows ``lo <= P a + Q b <= hi`` (arrays ``(N, R)``) with a label per row."""

    P: np.ndarray
    Q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    labels: tuple[str, ...]

    @staticmethod
    def stack(parts: list[StageRows]) -> StageRows:
        return StageRows(
            np.concatenate([p.P for p in parts], axis=1),
            np.concatenate([p.Q for p in parts], axis=1),
            np.concatenate([p.lo for p in parts], axis=1),
            np.concatenate([p.hi for p in parts], axis=1),
            tuple(label for p in parts for label in p.labels),
        )


def torque_rows(pts: PathCoefficients, lam: float, ds: np.ndarray, effort: np.ndarray,
                alpha: np.ndarray, joint_names: tuple[str, ...],
                b_bar: np.ndarray | None = None) -> StageRows:
    """Joint torque limits |tau_j| <= effort_j (N m) at ``s_k + lam ds_k`` of every interval.

    ``pts`` holds the path coefficients at those N points, ``alpha`` (``(N, n)``, N m) the
    correction there. ``b_bar`` (``(N,)``): sd^2 there to linearize viscous friction around; None
    drops the viscous term (first SCP iteration).
    """
    c = pts.c
    offset = pts.g + alpha + pts.coulomb
    if b_bar is not None and np.any(pts.viscous):
        root = np.sqrt(np.maximum(b_bar, 1e-6))[:, None]
        c = c + pts.viscous / (2.0 * root)
        offset = offset + pts.viscous * root / 2.0
    P = pts.m + c * (2.0 * lam * ds[:, None])
    return StageRows(P, np.array(c), -effort - offset, effort - offset,
                     tuple(f"torque limit of joint '{j}'" for j in joint_names))


def acceleration_rows(pts: PathCoefficients, lam: float, ds: np.ndarray,
                      acceleration: np.ndarray, joint_names: tuple[str, ...]) -> StageRows:
    """Joint acceleration limits |q' a + q'' b| <= acceleration_j (rad/s^2) at ``s_k + lam ds_k``.

    Joints with an infinite limit get no row.
    """
    keep = np.isfinite(acceleration)
    dq, ddq = pts.dq[:, keep], pts.ddq[:, keep]
    acc = acceleration[keep]
    P = dq + ddq * (2.0 * lam * ds[:, None])
    lo = np.broadcast_to(-acc, P.shape).copy()
    return StageRows(P, ddq.copy(), lo, -lo,
                     tuple(f"acceleration limit of joint '{j}'"
                           for j, k in zip(joint_names, keep) if k))


def velocity_bounds(dq: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Bound on b = sd^2 from |q'_j sd| <= velocity_j (rad/s): ``(K,)`` from q' ``(K, n)``."""
    with np.errstate(divide="ignore"):
        per_joint = (velocity[None, :] / np.abs(dq)) ** 2
    return np.minimum(np.min(per_joint, axis=1), B_CAP)


def node_velocity_bounds(dq: np.ndarray, dq_mid: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Node bounds on b that also keep the velocity limit at every interval midpoint.

    ``dq`` (``(N+1, n)``) is q' at the nodes, ``dq_mid`` (``(N, n)``) at the midpoints. b is
    linear in s inside an interval, so the midpoint needs ``(b_k + b_(k+1)) / 2 <= bm_k``. That
    row couples b_k and b_(k+1) with coefficients of equal sign, which the reachability sweep
    cannot optimize exactly; instead each node bound is lowered by the chord excess
    ``e_k = (b_max_k + b_max_(k+1)) / 2 - bm_k`` of its two intervals (O(ds^2), zero where the
    bound curve is convex), which implies the midpoint row and keeps only node bounds.
    """
    node = velocity_bounds(dq, velocity)
    mid = velocity_bounds(dq_mid, velocity)
    excess = np.maximum(0.5 * (node[:-1] + node[1:]) - mid, 0.0)
    lower = np.maximum(np.append(excess, 0.0), np.insert(excess, 0, 0.0))
    return np.maximum(node - lower, 0.0)
