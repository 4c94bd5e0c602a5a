"""One learning step: from a measured run to the next model correction alpha(s) (no ROS).

Steps of :meth:`ModelCorrectionLearner.learn`:

1. Validate the run and refuse bad data with :class:`RunRejected`: joint names and order, array
   shapes, finite values, strictly increasing sample times without gaps
   (:func:`ilc_learner.gaps.gap_limit`; a gap is reported with its time and size), coverage of the
   whole reference. Samples are taken by stamp: jittered, decimated runs with bridged gaps are
   resampled onto a uniform grid at their median period (:mod:`ilc_learner.stamp_resampling`),
   a known ``torque_delay`` of the measured effort is compensated there.
2. Differentiate the measured positions with the zero-phase filter of
   :mod:`ilc_learner.differentiation` over the whole run, including any samples before t = 0 and
   after the reference's end. With ``filter_torque`` (default) the measured torque goes through
   the same filter, so that both sides of the mismatch see the same smoothing (a step of the
   time-optimal torque and the resulting step of the acceleration are smoothed alike, and the
   torque noise is removed in the same band). Measured on the MuJoCo plant with the exact model,
   no noise, a time-optimal (bang-bang) reference on the 2-DOF arm, 20 Hz: max |alpha| 0.04 N m
   with the torque filtered, 14.6 N m without.
3. ``dtau = tau_m - T(q_f, qd_f, qdd_f)`` with the nominal model's inverse dynamics (rigid body +
   modelled friction), N m, on the *trusted* samples: ``0 <= t <= reference duration`` and at
   least ``edge_periods / cutoff_hz`` seconds (default 2 / cutoff_hz, 0.1 s at 20 Hz) away from
   the first and last sample of the record. Near a record edge the filter cannot know the
   torque before/after it (the acceleration step at the start of a time-optimal motion is then
   mis-estimated by up to half its size; on the 2-DOF arm with a fast test motion and a 20 Hz
   cutoff: 12 N m at the first sample, 0.13 N m after 75 ms, 0.03 N m after 100 ms). A run that
   includes that much time at rest before the start and after
   the end (pre-/post-roll) is learned over the whole path; otherwise the path stretch run in the
   first/last edge interval is not learned and alpha there holds the nearest learned value
   (:attr:`LearnDiagnostics.learned_s_range`).
4. Path coordinate of each sample = s of the *reference* at the same time: the reference's
   positions are projected on the path (:meth:`JointPath.progress`) and interpolated to the sample
   times. Tracking errors therefore do not move samples along the path, and runs of different
   durations share one coordinate.
5. Hybrid mode (an ``identifier``, :mod:`ilc_learner.identification`): the samples and ``dtau``
   are added to the identification's normal equations (all runs so far), the physically
   consistent parameters are identified, and alpha is learned on the residual
   ``dtau - Y theta`` instead of ``dtau``.
   A **hold** (a reference that stays at one path point, the safe start's iteration 0 in hybrid
   mode) only adds to the identification: its samples all have the same s, so they say nothing
   about alpha along the path, and alpha is carried over unchanged (zero after none).
6. Bin-average ``dtau`` (or the residual) onto the learner's uniform grid of ``grid_samples``
   path points and solve the regularized problem with the previous correction re-gridded onto
   the same grid (:meth:`ModelCorrectionLearner.solve`): ``objective="squared"`` the closed form
   of :func:`ilc_learner.correction.solve_correction`, ``"paper"`` eq. 7 with plain norms
   (:class:`ilc_learner.correction_socp.PaperCorrectionSolver`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from robot_path.finite import joint_array_problem
from robot_path.measured_run import MeasuredRun
from robot_path.parametric import ParametricCorrection
from robot_path.path import JointPath
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.reference import (
    JointReference,
    ReferenceError,
    joint_names_problem,
    validate_reference,
)
from robot_path.robot_model import RobotModel

from ilc_learner.correction import CorrectionWeights, solve_correction
from ilc_learner.correction_socp import PaperCorrectionSolver
from ilc_learner.differentiation import MIN_SAMPLES, check_increasing, differentiate, lowpass
from ilc_learner.gaps import gap_limit
from ilc_learner.identification import ParametricIdentifier
from ilc_learner.path_resampling import (
    path_coordinate_at,
    regrid_correction,
    resample_on_grid,
    uniform_grid,
)
from ilc_learner.stamp_resampling import uniform_run

#: Correction objectives: squared norms (closed form) or the paper's plain norms (SOCP).
OBJECTIVES = ("squared", "paper")
#: A reference whose path coordinate spans at most this (dimensionless) is a hold.
HOLD_SPAN = 1e-9


class RunRejected(ValueError):  # noqa: N818 (the name says what happened to the run)
    """A measured run (or its reference) cannot be learned from; the message says why and where."""


@dataclass(frozen=True, kw_only=True)
class LearnDiagnostics:
    """Figures of one learning step.

    Attributes:
        iteration: iteration the run belongs to.
        samples_used: run samples with 0 <= t <= reference duration.
        sample_period_s: measured sample period, s.
        reference_duration_s: duration of the executed reference, s.
        empty_cells: grid cells without any sample (filled by interpolation).
        dtau_grid: mismatch on the grid ``(M, n)``, N m.
        dtau_rms_per_joint: RMS of ``dtau_grid`` per joint ``(n,)``, N m.
        alpha_change_norm: RMS of alpha minus the previous correction on the grid, N m.
        max_path_deviation_rad: largest distance of a reference point from the path, rad.
        learned_s_range: path interval ``(s_first, s_last)`` covered by trusted samples.
    """

    iteration: int
    samples_used: int
    sample_period_s: float
    reference_duration_s: float
    empty_cells: int
    dtau_grid: np.ndarray
    dtau_rms_per_joint: np.ndarray
    alpha_change_norm: float
    max_path_deviation_rad: float
    learned_s_range: tuple[float, float]


@dataclass(frozen=True)
class LearnResult:
    """Result of one learning step.

    Attributes:
        correction: new alpha on the learner grid (s in [0, 1]), ``iteration`` = the run's.
        dtau_norm: RMS over grid and joints of the mismatch dtau on the grid, N m.
        alpha_norm: RMS of the new alpha, N m.
        diagnostics: :class:`LearnDiagnostics`.
        parametric: hybrid mode: the identified parameters (all runs so far), else None.
        residual_norm: hybrid mode: RMS of ``dtau - Y theta`` on the grid, N m (what alpha
            learns), else equal to ``dtau_norm``.
    """

    correction: PathCorrection
    dtau_norm: float
    alpha_norm: float
    diagnostics: LearnDiagnostics
    parametric: ParametricCorrection | None = None
    residual_norm: float = float("nan")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


class ModelCorrectionLearner:
    """Learns alpha(s) from measured runs along ``path`` with the nominal model ``robot``.

    Args:
        robot: nominal model (what the planner believes); its joint order is the learner's.
        path: the geometric path the references follow.
        weights: :class:`CorrectionWeights` (g1, g2, g3).
        cutoff_hz: -6 dB frequency of the zero-phase filter used to differentiate q_m, Hz.
        grid_samples: number M of uniform path points of the learned correction.
        filter_torque: filter tau_m with the same filter (see module docstring).
        edge_periods: samples closer than ``edge_periods / cutoff_hz`` s to the record's first or
            last sample are not learned from (filter edge transient).
        period_tolerance: deviation of a sample step from the period, fraction of it, up to
            which the run is taken as uniformly sampled as it is (beyond: resampled by stamp).
        path_tolerance: largest allowed distance (rad) of a reference point from ``path``.
        objective: ``"squared"`` (squared norms, closed form) or ``"paper"`` (eq. 7 as written,
            plain norms, an SOCP); see :data:`OBJECTIVES`.
        max_gap: longest step between samples bridged by interpolation, s (a step is always
            allowed up to 1.5 median periods); a longer one refuses the run.
        torque_delay: known lag of the measured torque behind the applied one, s (compensated).
        identifier: hybrid mode: identifies a parametric mismatch before alpha (None: alpha
            only, the paper's method).
    """

    def __init__(self, robot: RobotModel, path: JointPath, weights: CorrectionWeights,
                 cutoff_hz: float = 20.0, grid_samples: int = 201, *,
                 filter_torque: bool = True, edge_periods: float = 2.0,
                 period_tolerance: float = 0.01, path_tolerance: float = 1e-3,
                 objective: str = "squared", max_gap: float = 0.0,
                 torque_delay: float = 0.0,
                 identifier: ParametricIdentifier | None = None) -> None:
        if path.dof != robot.dof:
            raise ValueError(f"path has {path.dof} joints, robot '{robot.name}' has {robot.dof}")
        if not isinstance(weights, CorrectionWeights):
            raise TypeError(f"weights must be CorrectionWeights, got {type(weights).__name__}")
        if not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise ValueError(f"cutoff_hz must be a positive frequency in Hz, got {cutoff_hz}")
        if not (np.isfinite(edge_periods) and edge_periods >= 0):
            raise ValueError(f"edge_periods must be finite and >= 0, got {edge_periods}")
        if not (0 < period_tolerance < 0.5):
            raise ValueError(f"learner.period_tolerance must be in (0, 0.5), got "
                             f"{period_tolerance}")
        if objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got "
                             f"{objective!r}")
        if not (np.isfinite(max_gap) and max_gap >= 0):
            raise ValueError(f"learner.max_gap must be finite and >= 0 s, got {max_gap}")
        if not (np.isfinite(torque_delay) and torque_delay >= 0):
            raise ValueError(f"learner.torque_delay must be finite and >= 0 s, got "
                             f"{torque_delay}")
        self.max_gap = float(max_gap)
        self.torque_delay = float(torque_delay)
        self.robot = robot
        self.path = path
        self.weights = weights
        self.cutoff_hz = float(cutoff_hz)
        self.grid = uniform_grid(grid_samples)
        self.filter_torque = filter_torque
        self.edge_periods = float(edge_periods)
        self.period_tolerance = period_tolerance
        self.path_tolerance = path_tolerance
        self.objective = objective
        #: The eq. 7 solver (``objective="paper"``; None for ``"squared"``).
        self.paper_solver = PaperCorrectionSolver(weights) if objective == "paper" else None
        self.identifier = identifier

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    def solve(self, dtau: np.ndarray, alpha_prev: np.ndarray | None) -> np.ndarray:
        """Correction ``(M, n)`` N m from the mismatch ``dtau`` and the previous correction on
        the same grid (None: 0) by the learner's objective and weights.

        Raises:
            ValueError: bad shapes or non-finite values.
            CorrectionSolveError: (``paper``) the conic solver failed; names the joint.
        """
        if self.paper_solver is not None:
            return self.paper_solver.solve(dtau, alpha_prev, self.joint_names)
        return solve_correction(dtau, alpha_prev, self.weights)

    # ------------------------------------------------------------------ validation
    def _check_names(self, names: tuple[str, ...], what: str) -> None:
        problem = joint_names_problem(names, self.joint_names, "the model's", what)
        if problem:
            raise RunRejected(problem)

    def validate_run(self, run: MeasuredRun, reference: JointReference) -> float:
        """Raise :class:`RunRejected` unless ``run`` is fit to learn from; return its period (s)."""
        try:
            validate_reference(reference, self.joint_names)
        except ReferenceError as e:
            raise RunRejected(f"reference rejected: {e}") from e
        if reference.t.size < 2 or reference.duration <= 0:
            raise RunRejected(f"reference has {reference.t.size} point(s) and duration "
                              f"{reference.duration} s: nothing to learn from")
        self._check_names(run.joint_names, "run")
        t = np.asarray(run.t, dtype=float)
        if t.ndim != 1:
            raise RunRejected(f"run times have shape {t.shape}, expected (K,)")
        k = t.size
        if k < MIN_SAMPLES:
            raise RunRejected(f"run has {k} samples, need at least {MIN_SAMPLES}")
        if not np.isfinite(t).all():
            i = int(np.flatnonzero(~np.isfinite(t))[0])
            raise RunRejected(f"run time of sample {i} is not finite ({t[i]})")
        for name in ("q_m", "qd_m", "tau_m"):
            arr = np.asarray(getattr(run, name), dtype=float)
            problem = joint_array_problem(arr, k, self.joint_names,
                                          lambda i: f"sample {i} (t = {t[i]:.4f} s)")
            if problem is not None:
                raise RunRejected(f"run {name} {problem}")
        try:
            check_increasing(t, "run times")
        except ValueError as e:
            raise RunRejected(str(e)) from None
        step = np.diff(t)
        dt = float(np.median(step))
        if self.cutoff_hz >= 0.5 / dt:
            raise RunRejected(
                f"joint_states come every {dt * 1e3:.4g} ms ({1 / dt:.4g} Hz): too slow for "
                f"learner.cutoff_hz = {self.cutoff_hz:g} Hz (Nyquist {0.5 / dt:.4g} Hz); were "
                "they a robot at rest (a simulator idles at sim.idle_rate_hz) instead of this "
                "reference's run?")
        gap = step > gap_limit(dt, self.max_gap)
        if gap.any():
            i = int(np.flatnonzero(gap)[0])
            missing = round(step[i] / dt) - 1
            raise RunRejected(
                f"gap in the run after t = {t[i]:.4f} s: next sample {step[i] * 1e3:.4g} ms "
                f"later, about {missing} sample(s) missing (period {dt * 1e3:.4g} ms, "
                f"learner.max_gap {self.max_gap * 1e3:g} ms); {int(gap.sum())} gap(s) in total"
            )
        edge = max(0.5 * dt, self.max_gap)
        if t[0] > edge:
            raise RunRejected(f"run starts at t = {t[0]:.4f} s, after the reference start "
                              "(beginning of the run missing)")
        if t[-1] < reference.duration - edge:
            covered = 100.0 * max(t[-1], 0.0) / reference.duration
            raise RunRejected(f"incomplete run: last sample at t = {t[-1]:.4f} s but the "
                              f"reference lasts {reference.duration:.4f} s ({covered:.1f} % "
                              "covered)")
        return dt

    # ------------------------------------------------------------------ learning
    def reference_progress(self, reference: JointReference) -> tuple[np.ndarray, float]:
        """Path coordinate of each reference point ``(L,)`` and the largest distance from the
        path of a reference point (rad); raises :class:`RunRejected` above ``path_tolerance``."""
        s_ref = self.path.progress(reference.positions)
        dev = np.linalg.norm(self.path.q(s_ref) - reference.positions, axis=1)
        worst = int(np.argmax(dev))
        if dev[worst] > self.path_tolerance:
            raise RunRejected(f"reference does not follow the learner's path: point {worst} "
                              f"(t = {reference.t[worst]:.4f} s) is {dev[worst]:.3g} rad away "
                              f"(tolerance {self.path_tolerance:g} rad)")
        return s_ref, float(dev[worst])

    def learn(self, run: MeasuredRun, reference: JointReference,
              previous: PathCorrection | None, iteration: int) -> LearnResult:
        """New correction from ``run`` (executing ``reference``) and the ``previous`` correction.

        Raises:
            RunRejected: the run or reference is unfit (see :meth:`validate_run`).
            CorrectionError: ``previous`` is for other joints.
            CorrectionSolveError: (``paper``) the conic solver failed; names the joint.
        """
        dt = self.validate_run(run, reference)
        run, _ = uniform_run(run, dt, self.period_tolerance, self.torque_delay)
        if previous is not None and tuple(previous.joint_names) != self.joint_names:
            raise CorrectionError(f"previous correction joints {list(previous.joint_names)} do "
                                  f"not match the model's {list(self.joint_names)}")
        s_ref, deviation = self.reference_progress(reference)

        t = np.asarray(run.t, dtype=float)
        motion = differentiate(t, run.q_m, self.cutoff_hz, padding="rest",
                               tolerance=self.period_tolerance)
        tau = np.asarray(run.tau_m, dtype=float)
        if self.filter_torque:
            tau = lowpass(t, tau, self.cutoff_hz, padding="rest",
                          tolerance=self.period_tolerance)
        edge = self.edge_periods / self.cutoff_hz
        first, last = max(0.0, t[0] + edge), min(reference.duration, t[-1] - edge)
        use = (t >= first - 1e-9) & (t <= last + 1e-9)
        if use.sum() < MIN_SAMPLES:
            raise RunRejected(
                f"run too short for the filter: {int(use.sum())} samples lie in [0, "
                f"{reference.duration:.4f}] s and {edge:.4f} s (edge_periods / cutoff_hz) away "
                f"from the record's ends [{t[0]:.4f}, {t[-1]:.4f}] s; record more time at rest "
                "before and after the motion"
            )
        model_tau = self.robot.inverse_dynamics(motion.q[use], motion.qd[use], motion.qdd[use])
        dtau = tau[use] - model_tau

        try:
            s = path_coordinate_at(t[use], reference.t, s_ref)
        except ValueError as e:
            raise RunRejected(f"reference rejected: {e}") from e
        parametric = None
        target = dtau
        if self.identifier is not None:
            qf, qdf, qddf = motion.q[use], motion.qd[use], motion.qdd[use]
            y = self.identifier.regressor(qf, qdf, qddf)  # once: a pinocchio call per sample
            self.identifier.add(qf, qdf, qddf, dtau, iteration=int(iteration), regressor=y)
            parametric = self.identifier.solve(int(iteration))
            target = dtau - self.identifier.predict(parametric, qf, qdf, qddf, regressor=y)
        binned = resample_on_grid(s, dtau, self.grid)
        residual = binned if target is dtau else resample_on_grid(s, target, self.grid)
        prev = None if previous is None else regrid_correction(previous, self.grid).alpha
        if np.ptp(s_ref) <= HOLD_SPAN:  # a hold: identification only, alpha carried over
            alpha = np.zeros_like(residual.values) if prev is None else prev.copy()
        else:
            alpha = self.solve(residual.values, prev)
        correction = PathCorrection(self.grid.copy(), alpha, self.joint_names, int(iteration))
        change = alpha if prev is None else alpha - prev
        diagnostics = LearnDiagnostics(
            iteration=int(iteration),
            samples_used=int(use.sum()),
            sample_period_s=dt,
            reference_duration_s=reference.duration,
            empty_cells=int((binned.counts == 0).sum()),
            dtau_grid=binned.values,
            dtau_rms_per_joint=np.sqrt(np.mean(binned.values ** 2, axis=0)),
            alpha_change_norm=_rms(change),
            max_path_deviation_rad=deviation,
            learned_s_range=(float(s[0]), float(s[-1])),
        )
        return LearnResult(correction, _rms(binned.values), _rms(alpha), diagnostics,
                           parametric, _rms(residual.values))
