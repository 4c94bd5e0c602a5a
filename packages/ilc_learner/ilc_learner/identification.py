"""Parametric identification of the model mismatch (hybrid mode; pure Python, no ROS).

From the same filtered samples the learner uses (``q, qd, qdd`` of the zero-phase filter, the
mismatch ``dtau = tau_m - T_nominal``, N m), the mismatch is modelled as linear in
``theta = (phi, f_c, f_v, i_a)``::

    dtau_k = Y_p(q_k, qd_k, qdd_k) phi + diag(sign qd_k) f_c + diag(qd_k) f_v + diag(qdd_k) i_a

``Y_p`` (``(n, 10)``) is pinocchio's joint torque regressor (``computeJointTorqueRegressor``)
restricted to the 10 columns of the joint that carries the payload body, so ``phi`` are the
payload's inertial parameters in that joint's frame (converted to the payload body frame for the
:class:`~robot_path.parametric.ParametricCorrection`); ``f_c`` Coulomb friction N m, ``f_v``
viscous friction N m s/rad, ``i_a`` armature kg m^2, per joint. Each joint's rows are divided by
its torque limit (so that a wrist counts as much as the shoulder).

**Regularized least squares over all runs so far.** The normal equations of every run are
accumulated (``A'A``, ``A'b``), and ``theta`` minimizes

    ||A theta - b||^2 + rho * mean(diag(A'A)) * ||theta||^2

(``rho`` = ``learner.id_regularization``, dimensionless): parameters the runs do not excite
(inertia about an axis that never turns, say) stay near 0, i.e. at the nominal model.

**Physical consistency.** When the unconstrained minimizer has a pseudo-inertia that is not
positive semidefinite or a negative friction/armature, the same quadratic is minimized under the
constraints: with ``H = A'A + reg = L L'`` the objective is ``||L' theta - L^-1 A'b||^2``, solved
by ``scipy.optimize.least_squares`` (trust-region reflective) over ``J = U U'`` (``U`` upper
triangular with a positive diagonal: 10 free numbers, every such J is PSD) and bounds >= 0 on
the joint parameters, started from the eigenvalue-clipped unconstrained solution.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from robot_path.parametric import (
    ParametricCorrection,
    payload_joint,
    phi_to_pseudo,
    pseudo_to_phi,
    transform_phi,
)
from robot_path.robot_model import RobotModel
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.optimize import least_squares

#: Relative size of the smallest pseudo-inertia eigenvalue after clipping (start point only).
_CLIP = 1e-9
_LOG_BOUND = 40.0


class ParametricIdentifier:
    """Accumulates runs and identifies a :class:`ParametricCorrection` for ``robot``.

    Args:
        robot: nominal model (its pinocchio model gives the regressor, its limits the row
            weights).
        payload_body: body (pinocchio frame) the payload is attached to.
        regularization: ``rho`` (dimensionless, >= 0), see the module docstring.
    """

    def __init__(self, robot: RobotModel, payload_body: str = "tool0",
                 regularization: float = 1e-6) -> None:
        if not (np.isfinite(regularization) and regularization >= 0):
            raise ValueError(f"regularization must be finite and >= 0, got {regularization}")
        self.robot = robot
        self.payload_body = payload_body
        self.regularization = float(regularization)
        self._model = robot.model
        self._data = self._model.createData()
        self._joint, self._placement = payload_joint(self._model, payload_body)
        n = robot.dof
        self.n_params = 10 + 3 * n
        self._weight = 1.0 / np.where(np.isfinite(robot.limits.effort) & (robot.limits.effort > 0),
                                      robot.limits.effort, 1.0)
        self.ata = np.zeros((self.n_params, self.n_params))
        self.atb = np.zeros(self.n_params)
        self.rows = 0

    # ------------------------------------------------------------------ regressor
    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Unweighted regressor ``(K, n, 10 + 3n)`` at the samples (rad, rad/s, rad/s^2)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
        k, n = q.shape
        c0 = 10 * (self._joint - 1)
        out = np.zeros((k, n, self.n_params))
        m, d = self._model, self._data
        for i in range(k):
            out[i, :, :10] = pin.computeJointTorqueRegressor(m, d, q[i], qd[i], qdd[i])[
                :, c0:c0 + 10]
        idx = np.arange(n)
        out[:, idx, 10 + idx] = np.sign(qd)
        out[:, idx, 10 + n + idx] = qd
        out[:, idx, 10 + 2 * n + idx] = qdd
        return out

    def add(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, dtau: np.ndarray) -> None:
        """Add one run's samples (``(K, n)`` each; ``dtau`` N m) to the normal equations."""
        y = self.regressor(q, qd, qdd) * self._weight[None, :, None]
        b = np.asarray(dtau, float) * self._weight[None, :]
        if not (np.isfinite(y).all() and np.isfinite(b).all()):
            raise ValueError("identification data are not finite")
        a = y.reshape(-1, self.n_params)
        self.ata += a.T @ a
        self.atb += a.T @ b.ravel()
        self.rows += a.shape[0]

    # ------------------------------------------------------------------ solve
    def _split(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return theta[:10], theta[10:]

    def solve(self, iteration: int = -1) -> ParametricCorrection:
        """The consistent regularized least-squares estimate from every run added so far."""
        n = self.robot.dof
        if self.rows == 0:
            return ParametricCorrection.zero(self.robot.joint_names, self.payload_body)
        scale = float(np.mean(np.diag(self.ata))) or 1.0
        h = self.ata + (self.regularization * scale + 1e-12 * scale) * np.eye(self.n_params)
        theta = cho_solve(cho_factor(h), self.atb)
        phi, joint = self._split(theta)
        if np.linalg.eigvalsh(phi_to_pseudo(phi))[0] < 0 or (joint < 0).any():
            theta = self._constrained(h, theta)
            phi, joint = self._split(theta)
        phi_body = transform_phi(phi, self._placement.inverse())
        return ParametricCorrection(self.robot.joint_names, self.payload_body, phi_body,
                                    joint[:n], joint[n:2 * n], joint[2 * n:], int(iteration))

    def _constrained(self, h: np.ndarray, theta0: np.ndarray) -> np.ndarray:
        low = np.linalg.cholesky(h)
        target = solve_triangular(low, self.atb, lower=True)
        phi0, joint0 = self._split(theta0)
        j0 = phi_to_pseudo(phi0)
        w, v = np.linalg.eigh(j0)
        w = np.maximum(w, _CLIP * max(1.0, float(np.abs(w).max())))
        u0 = _upper_cholesky(v @ np.diag(w) @ v.T)
        iu = np.triu_indices(4, 1)
        x0 = np.concatenate([np.log(np.diag(u0)), u0[iu], np.maximum(joint0, 0.0)])
        # log of U's diagonal bounded so that exp() stays finite (mass up to e^20 kg)
        x0[:4] = np.clip(x0[:4], -_LOG_BOUND, 10.0)
        lo = np.concatenate([np.full(4, -_LOG_BOUND), np.full(6, -np.inf), np.zeros(joint0.size)])
        hi = np.concatenate([np.full(4, 10.0), np.full(6 + joint0.size, np.inf)])

        def theta_of(x: np.ndarray) -> np.ndarray:
            u = np.diag(np.exp(x[:4]))
            u[iu] = x[4:10]
            return np.concatenate([pseudo_to_phi(u @ u.T), x[10:]])

        def residual(x: np.ndarray) -> np.ndarray:
            return low.T @ theta_of(x) - target

        sol = least_squares(residual, x0, bounds=(lo, hi), method="trf",
                            x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
        return theta_of(sol.x)

    def predict(self, correction: ParametricCorrection, q: np.ndarray, qd: np.ndarray,
                qdd: np.ndarray) -> np.ndarray:
        """Torque ``(K, n)`` (N m) of ``correction`` at the samples: ``Y theta``."""
        phi_joint = transform_phi(correction.payload, self._placement)
        theta = np.concatenate([phi_joint, correction.coulomb, correction.viscous,
                                correction.armature])
        return self.regressor(q, qd, qdd) @ theta


def _upper_cholesky(j: np.ndarray) -> np.ndarray:
    """Upper-triangular U with J = U U' (J positive definite)."""
    p = np.eye(4)[::-1]
    low = np.linalg.cholesky(p @ j @ p)
    return p @ low @ p
