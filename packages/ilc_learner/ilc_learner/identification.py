"""Parametric identification of the model mismatch (hybrid mode; pure Python, no ROS).

From the same filtered samples the learner uses (``q, qd, qdd`` of the zero-phase filter, the
mismatch ``dtau = tau_m - T_nominal``, N m), the mismatch is modelled as linear in
``theta = (phi, f_c, f_v, i_a)``::

    dtau_k = Y_p(q_k, qd_k, qdd_k) phi + diag(sgn qd_k) f_c + diag(qd_k) f_v + diag(qdd_k) i_a

``Y_p`` (``(n, 10)``) is pinocchio's joint torque regressor (``computeJointTorqueRegressor``)
restricted to the 10 columns of the joint that carries the payload body, so ``phi`` are the
payload's inertial parameters in that joint's frame (converted to the payload body frame for the
:class:`~robot_path.parametric.ParametricCorrection`); ``f_c`` Coulomb friction N m, ``f_v``
viscous friction N m s/rad, ``i_a`` armature kg m^2, per joint. Each joint's rows are divided by
its torque limit (so that a wrist counts as much as the shoulder). ``sgn`` is the sign smoothed
over :data:`COULOMB_VELOCITY` (``tanh(qd / 0.01 rad/s)``).

**Regularized least squares over all runs so far.** The normal equations of every run are
accumulated (``A'A``, ``A'b``), and ``theta`` minimizes

    ||A theta - b||^2 + rho * mean(diag(A'A)) * ||theta||^2

(``rho`` = ``learner.id_regularization``, dimensionless): parameters the runs do not excite
(inertia about an axis that never turns, say) stay near 0, i.e. at the nominal model. The
newest :data:`KEEP_RUNS` runs are kept apart, keyed by iteration, the older ones folded into one
sum (in run order, so the sums are those of plain accumulation): a repeated run (a retry)
replaces its first try instead of counting twice, and :meth:`ParametricIdentifier.state` /
:meth:`~ParametricIdentifier.restore` carry everything to a restarted learner
(:class:`~robot_path.parametric.NormalEquations`, constant size).

**Physical consistency.** The payload's pseudo-inertia must be positive semidefinite, and each
joint's friction and armature, nominal + identified, must stay >= 0: an identified coefficient
may be negative down to minus the nominal one (a description's friction the plant does not show,
e.g. MuJoCo's soft ``frictionloss`` on a light joint, is then taken off instead of being pushed
into the payload's COM). When the unconstrained minimizer breaks a constraint, the same quadratic
is minimized under the constraints (a convex problem: a quadratic over the 4x4 PSD cone and a
shifted nonnegative orthant),
solved by a small primal barrier (interior-point) method with Newton steps
(:meth:`ParametricIdentifier._constrained`), started from the eigenvalue-clipped unconstrained
solution. It is exact to ~1e-13 of the objective's scale, deterministic (the same optimum to
the last digits when it lies on the cone's boundary) and takes milliseconds.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from robot_path.parametric import (
    NormalEquations,
    ParametricCorrection,
    ParametricError,
    payload_joint,
    phi_to_pseudo,
    pseudo_to_phi,
    transform_phi,
)
from robot_path.robot_model import RobotModel
from scipy.linalg import cho_factor, cho_solve

#: Relative size of the smallest eigenvalue / joint parameter of the barrier's start point.
_START = 1e-3
#: Velocity (rad/s) of the smoothed sign in the Coulomb column: samples at rest (filtered noise
#: of ~1e-5 rad/s) then carry no Coulomb torque of random sign, and the estimate does not jump
#: when a near-zero velocity changes sign by rounding.
COULOMB_VELOCITY = 1e-2
#: Runs kept apart from the folded sum: the newest run can be repeated (a retry after a lost
#: correction or a restart), and its repeat replaces its data instead of counting twice.
KEEP_RUNS = 2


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
        #: lower bounds of the joint parameters (N m, N m s/rad, kg m^2): minus the nominal
        #: model's, so that nominal + identified stays >= 0
        self._lower = -np.concatenate([robot.coulomb, robot.viscous,
                                       np.asarray(self._model.armature, float)])
        self._weight = 1.0 / np.where(np.isfinite(robot.limits.effort) & (robot.limits.effort > 0),
                                      robot.limits.effort, 1.0)
        p = self.n_params
        #: every run folded together: (newest iteration or -1, samples, A'b, A'A)
        self._base: tuple[int, int, np.ndarray, np.ndarray] = (-1, 0, np.zeros(p),
                                                                np.zeros((p, p)))
        #: the newest runs, apart: iteration -> (samples, A'b, A'A)
        self._runs: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}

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
        out[:, idx, 10 + idx] = np.tanh(qd / COULOMB_VELOCITY)
        out[:, idx, 10 + n + idx] = qd
        out[:, idx, 10 + 2 * n + idx] = qdd
        return out

    def add(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, dtau: np.ndarray,
            iteration: int | None = None, regressor: np.ndarray | None = None) -> None:
        """Add the samples (``(K, n)`` each; ``dtau`` N m) of run ``iteration`` (None: the run
        after the newest) to the normal equations. ``regressor``: :meth:`regressor` of these
        samples if the caller has it (it is the costly part). A run of an iteration already
        added (a repeated run) replaces it; raises ValueError for one already folded into the
        base (only the newest :data:`KEEP_RUNS` runs can be replaced) or for non-finite data."""
        if iteration is None:
            iteration = self.iteration + 1
        if iteration <= self._base[0]:
            raise ValueError(f"run {iteration} is folded into the identification already (runs "
                             f"up to {self._base[0]}); only the newest {KEEP_RUNS} can be "
                             "repeated")
        y = self._regressor_of(q, qd, qdd, regressor) * self._weight[None, :, None]
        b = np.asarray(dtau, float) * self._weight[None, :]
        if not (np.isfinite(y).all() and np.isfinite(b).all()):
            raise ValueError("identification data are not finite")
        a = y.reshape(-1, self.n_params)
        self._runs[int(iteration)] = (a.shape[0], a.T @ b.ravel(), a.T @ a)
        while len(self._runs) > KEEP_RUNS:  # fold the oldest: the sums are added in run order
            k = min(self._runs)
            rows, atb, ata = self._runs.pop(k)
            _, rows0, atb0, ata0 = self._base
            self._base = (k, rows0 + rows, atb0 + atb, ata0 + ata)

    @property
    def iteration(self) -> int:
        """The newest run added (-1: none)."""
        return max(self._runs, default=self._base[0])

    def sums(self, through: int | None = None) -> tuple[int, np.ndarray, np.ndarray]:
        """(samples, A'b, A'A) over the runs up to iteration ``through`` (None: all)."""
        _, rows, atb, ata = self._base
        for k in sorted(self._runs):
            if through is None or k <= through:
                r, b, a = self._runs[k]
                rows, atb, ata = rows + r, atb + b, ata + a
        return rows, atb, ata

    @property
    def rows(self) -> int:
        """Weighted sample rows (K n) of every run added."""
        return self.sums()[0]

    def state(self) -> NormalEquations:
        """The accumulated data, for a restarted learner (:meth:`restore`)."""
        def row(k: int, rows: int, atb: np.ndarray, ata: np.ndarray) -> np.ndarray:
            return np.concatenate([[k, rows], atb, ata.ravel()])

        blocks = [row(*self._base)] + [row(k, *self._runs[k]) for k in sorted(self._runs)]
        return NormalEquations(self.robot.joint_names, self.payload_body, np.array(blocks))

    def restore(self, state: NormalEquations, through: int | None = None) -> None:
        """Go on from ``state`` (of :meth:`state`), keeping its runs up to iteration
        ``through`` (None: all); raises ParametricError when it does not fit this identifier
        or its base holds a later run."""
        if (tuple(state.joint_names) != self.robot.joint_names
                or state.payload_body != self.payload_body):
            raise ParametricError(f"normal equations of joints {list(state.joint_names)} and "
                                  f"payload body '{state.payload_body}' do not fit joints "
                                  f"{list(self.robot.joint_names)} and '{self.payload_body}'")
        p = self.n_params

        def split(row: np.ndarray) -> tuple[int, int, np.ndarray, np.ndarray]:
            return int(row[0]), int(row[1]), row[2:2 + p].copy(), row[2 + p:].reshape(p, p)

        base = split(state.blocks[0])
        if through is not None and base[0] > through:
            raise ParametricError(f"normal equations fold runs up to {base[0]}, after "
                                  f"iteration {through}")
        self._base = base
        self._runs = {k: (r, b, a) for k, r, b, a in map(split, state.blocks[1:])
                      if through is None or k <= through}

    # ------------------------------------------------------------------ solve
    def _split(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return theta[:10], theta[10:]

    def solve(self, iteration: int = -1) -> ParametricCorrection:
        """The consistent regularized least-squares estimate from the runs up to
        ``iteration`` (-1: every run added so far)."""
        n = self.robot.dof
        rows, atb, ata = self.sums(None if iteration < 0 else iteration)
        if rows == 0:
            return ParametricCorrection.zero(self.robot.joint_names, self.payload_body)
        scale = float(np.mean(np.diag(ata))) or 1.0
        h = ata + (self.regularization * scale + 1e-12 * scale) * np.eye(self.n_params)
        theta = cho_solve(cho_factor(h), atb)
        phi, joint = self._split(theta)
        if np.linalg.eigvalsh(phi_to_pseudo(phi))[0] < 0 or (joint < self._lower).any():
            theta = self._constrained(h, atb, theta)
            phi, joint = self._split(theta)
        phi_body = transform_phi(phi, self._placement.inverse())
        return ParametricCorrection(self.robot.joint_names, self.payload_body, phi_body,
                                    joint[:n], joint[n:2 * n], joint[2 * n:], int(iteration))

    def _constrained(self, h: np.ndarray, g: np.ndarray, theta0: np.ndarray) -> np.ndarray:
        """min 0.5 theta' h theta - g' theta (g = A'b) s.t. J(phi) PSD, joint parameters >= their
        bounds (minus the nominal ones), by a small primal barrier method: Newton steps on the
        objective ``- mu (logdet J + sum log (joint - bound))`` for mu falling by 10 per stage
        (exact to ~1e-12 of the objective's scale). Its line search evaluates only the
        objective; the barrier's derivatives are computed once per Newton step."""
        basis = np.array([phi_to_pseudo(e) for e in np.eye(10)])  # J = sum phi_k E_k
        nj = self.n_params - 10
        phi0, joint0 = self._split(theta0)
        w, v = np.linalg.eigh(phi_to_pseudo(phi0))
        floor = _START * max(float(np.abs(w).max()), 1e-12)
        phi = pseudo_to_phi(v @ np.diag(np.maximum(w, floor)) @ v.T)
        lower = self._lower
        slack0 = joint0 - lower
        joint = lower + np.maximum(slack0, _START * max(float(np.abs(slack0).max()), 1e-12))
        theta = np.concatenate([phi, joint])
        scale = max(abs(float(g @ theta0)), 1e-300)
        nu = 4 + nj  # barrier parameter: the duality gap is nu * mu

        def factor(th: np.ndarray) -> np.ndarray | None:
            """Cholesky factor of J(phi), None outside the barrier's domain."""
            try:
                c = np.linalg.cholesky(phi_to_pseudo(th[:10]))
            except np.linalg.LinAlgError:
                return None
            return None if (th[10:] <= lower).any() else c

        def objective(th: np.ndarray, c: np.ndarray, mu: float) -> float:
            """The objective at ``th`` (``c``: its :func:`factor`)."""
            log_barrier = 2.0 * np.log(np.diag(c)).sum() + np.log(th[10:] - lower).sum()
            return 0.5 * th @ h @ th - g @ th - mu * log_barrier

        def derivatives(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Gradient and Hessian of the log barrier at ``th``."""
            ji = np.linalg.inv(phi_to_pseudo(th[:10]))
            a = np.einsum("ij,kji->k", ji, basis)  # tr(J^-1 E_k)
            m = ji @ basis  # J^-1 E_k
            hb = np.zeros((self.n_params, self.n_params))
            hb[:10, :10] = np.einsum("kij,lji->kl", m, m)
            slack = th[10:] - lower
            hb[10:, 10:] = np.diag(1.0 / slack ** 2)
            return np.concatenate([a, 1.0 / slack]), hb

        # The line search only needs the objective's value: the derivatives are computed once
        # per Newton step, at the accepted point.
        mu = scale / nu
        c = factor(theta)
        while nu * mu > 1e-13 * scale:
            for _ in range(50):
                grad_b, hess_b = derivatives(theta)
                grad = h @ theta - g - mu * grad_b
                step = -np.linalg.solve(h + mu * hess_b, grad)
                decrement = -float(grad @ step)
                if decrement < 1e-15 * scale:
                    break
                # Backtracking: halve t until the objective decreases enough; at t <= 1e-12
                # the step is taken as it is, if inside the domain.
                f0, t = objective(theta, c, mu), 1.0
                while True:
                    trial = theta + t * step
                    c_t = factor(trial)
                    if t <= 1e-12 or (c_t is not None and
                                      objective(trial, c_t, mu) <= f0 - 0.25 * t * decrement):
                        break
                    t *= 0.5
                if c_t is None:
                    break  # outside the domain: this stage ends where it is
                theta, c = trial, c_t
            mu *= 0.1
        return theta

    def predict(self, correction: ParametricCorrection, q: np.ndarray, qd: np.ndarray,
                qdd: np.ndarray, regressor: np.ndarray | None = None) -> np.ndarray:
        """Torque ``(K, n)`` (N m) of ``correction`` at the samples: ``Y theta`` (``regressor``:
        ``Y``, :meth:`regressor` of these samples, if the caller has it)."""
        phi_joint = transform_phi(correction.payload, self._placement)
        theta = np.concatenate([phi_joint, correction.coulomb, correction.viscous,
                                correction.armature])
        return self._regressor_of(q, qd, qdd, regressor) @ theta

    def _regressor_of(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                      regressor: np.ndarray | None) -> np.ndarray:
        """``regressor`` after checking its shape against the samples, else computed."""
        if regressor is None:
            return self.regressor(q, qd, qdd)
        expected = (np.atleast_2d(q).shape[0], self.robot.dof, self.n_params)
        if np.shape(regressor) != expected:
            raise ValueError(f"regressor has shape {np.shape(regressor)}, expected {expected} "
                             "for these samples")
        return np.asarray(regressor, float)

