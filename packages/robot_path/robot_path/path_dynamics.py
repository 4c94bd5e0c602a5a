"""Robot dynamics projected onto a path: tau(s) = m(s) sdd + c(s) sd^2 + g(s) (+ friction, alpha).

With q = q(s), qd = q' sd, qdd = q' sdd + q'' sd^2, the rigid-body inverse dynamics becomes

    m(s) = M(q) q'(s)                         = rnea(q, 0, q') - g
    c(s) = M(q) q''(s) + C(q, q') q'(s)       = rnea(q, q', q'') - g
    g(s) = G(q)                               = rnea(q, 0, 0)

(pinocchio's ``rnea`` is quadratic in velocity, so ``rnea(q, q', q'')`` carries C(q, q') q').
Friction along the path, for sd > 0: ``coulomb * sign(q') + viscous * q' * sd``.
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
