"""Robot dynamics projected onto a path: tau(s) = m(s) sdd + c(s) sd^2 + g(s) (+ friction, alpha).

With q = q(s), qd = q' sd, qdd = q' sdd + q'' sd^2, the rigid-body inverse dynamics becomes

    m(s) = M(q) q'(s)                         = rnea(q, 0, q') - g
    c(s) = M(q) q''(s) + C(q, q') q'(s)       = rnea(q, q', q'') - g
    g(s) = G(q)                               = rnea(q, 0, 0)

(pinocchio's ``rnea`` is quadratic in velocity, so ``rnea(q, q', q'')`` carries C(q, q') q').
Friction along the path, for sd > 0: ``coulomb * sign(q') + viscous * q' * sd``. Torque-rate
limited plans smooth the Coulomb sign along the path (:func:`smoothed_coulomb_sign`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_path.path import JointPath
from robot_path.robot_model import RobotModel


@dataclass(frozen=True, kw_only=True)
class PathCoefficients:
    """Path-dynamics coefficients at points ``s`` (shape ``(K,)``); every array ``(K, n)``.

    Attributes:
        s: path coordinate.
        q, dq, ddq: q(s) rad, q'(s), q''(s).
        m: N m per unit sdd; c: N m per unit sd^2; g: N m (gravity).
        coulomb: N m, ``coulomb * sign(q')`` (the sign of joint velocity for sd > 0).
        viscous: N m per unit sd, ``viscous * q'``.
    """

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    m: np.ndarray
    c: np.ndarray
    g: np.ndarray
    coulomb: np.ndarray
    viscous: np.ndarray


def path_coefficients(robot: RobotModel, path: JointPath, s: np.ndarray) -> PathCoefficients:
    """Evaluate :class:`PathCoefficients` of ``robot`` along ``path`` at ``s`` (3 rnea/point)."""
    s = np.asarray(s, dtype=float)
    q, dq, ddq = path.q(s), path.dq(s), path.ddq(s)
    zero = np.zeros_like(q)
    g_ = robot.rnea(q, zero, zero)
    m_ = robot.rnea(q, zero, dq) - g_
    c_ = robot.rnea(q, dq, ddq) - g_
    return PathCoefficients(
        s=s, q=q, dq=dq, ddq=ddq, m=m_, c=c_, g=g_,
        coulomb=robot.coulomb * np.sign(dq),
        viscous=robot.viscous * dq,
    )


#: Path length (in s) over which :func:`smoothed_coulomb_sign` ramps the Coulomb sign from 0.
COULOMB_RAMP = 0.02
_ZERO_SAMPLES = 20001  # q' is searched for sign changes on this many points


def smoothed_coulomb_sign(path: JointPath, s: np.ndarray, ramp: float = COULOMB_RAMP) -> np.ndarray:
    """``(K, n)`` Coulomb sign of torque-rate-limited plans: ``sign(q'_j(s)) h(d_j(s) / ramp)``
    with ``d_j`` the distance in s to the nearest sign change of q'_j or path end (where the
    joint velocity is 0) and ``h(x) = 3x^2 - 2x^3`` up to 1 (then 1). Continuously differentiable
    in s and a function of s only (no sd), so in the planner it is an offset like gravity: the
    exact sign steps by 2 coulomb at a reversal and by coulomb at the start and end of the
    motion, which no torque-rate limit allows."""
    s = np.asarray(s, dtype=float)
    fine = np.linspace(0.0, 1.0, _ZERO_SAMPLES)
    dq = path.dq(fine)
    out = np.sign(path.dq(s))
    for j in range(dq.shape[1]):
        k = np.flatnonzero(np.sign(dq[:-1, j]) * np.sign(dq[1:, j]) < 0)
        y0, y1 = dq[k, j], dq[k + 1, j]
        zeros = np.concatenate([[0.0, 1.0], fine[k] + (fine[k + 1] - fine[k]) * y0 / (y0 - y1)])
        d = np.min(np.abs(s[:, None] - zeros[None, :]), axis=1)
        x = np.minimum(d / ramp, 1.0)
        out[:, j] *= x * x * (3.0 - 2.0 * x)
    return out
