"""Time-optimal path tracking with a learned torque correction (pure Python, no ROS).

Solves the Verscheure et al. (2009) problem along a fixed path with the model ``T + alpha``:
joint torque limits (including Coulomb friction and the additive correction alpha(s)), joint
velocity and acceleration limits, start and end at rest. Viscous friction makes the torque
constraint convex-concave in b = sd^2 (Debrouwere et al. 2013); it is handled by sequential convex
programming: linearize sqrt(b) around the previous solution and re-solve until the duration
settles. Each convex subproblem is solved by the O(N) sweeps of :mod:`topt_planner.reachability`.

With a torque-rate limit (``PlannerSettings.torque_rate_limit``), the solution above is the
starting point of a second SCP on the continuous-acceleration law
(:mod:`topt_planner.torque_rate`) and the plan is a
:class:`~robot_path.smooth_time_law.SmoothTimeLaw`.

Failures (invalid input, infeasible problem) come back as a :class:`PlanResult` with ``ok=False``
and a message naming the joint and the path position; no trajectory is produced then.
"""

from __future__ import annotations

import time
from dataclasses import KW_ONLY, dataclass, field, fields, replace

import numpy as np
from robot_path.path import JointPath
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.path_dynamics import PathCoefficients, path_coefficients, smoothed_coulomb_sign
from robot_path.robot_model import RobotModel
from robot_path.smooth_time_law import SmoothTimeLaw, feed_forward_coulomb_sign
from robot_path.time_law import SampledTrajectory, TimeLaw, sample_path_motion

from topt_planner.constraints import (
    StageRows,
    acceleration_rows,
    node_velocity_bounds,
    torque_rows,
    velocity_bounds,
)
from topt_planner.reachability import solve_reachability
from topt_planner.torque_rate import RateProblem, RateSCP, solve_torque_rate

RATE_GRADING = 12  # the end intervals of the rate grid are halved this many times


def graded_grid(grid: np.ndarray, levels: int) -> np.ndarray:
    """``grid`` with its first and last interval split geometrically: the points
    ``s_0 + ds 2^-i`` and ``s_N - ds 2^-i``, i = 1..levels."""
    fr = 2.0 ** -np.arange(levels, 0, -1)
    head = grid[0] + (grid[1] - grid[0]) * fr
    tail = grid[-1] - (grid[-1] - grid[-2]) * fr[::-1]
    return np.concatenate([grid[:1], head, grid[1:-1], tail, grid[-1:]])


def _take(coef: PathCoefficients, index: slice) -> PathCoefficients:
    """The coefficients at a subset of their points."""
    return replace(coef, **{f.name: getattr(coef, f.name)[index] for f in fields(coef)})


@dataclass(frozen=True, kw_only=True)
class PlannerSettings:
    """Planner options.

    Attributes:
        grid_intervals: N, number of path intervals.
        sample_period: output sample period, s (the controller period).
        effort_scale / velocity_scale / acceleration_scale: fraction of each datasheet limit the
            plan may use (1.0 = all of it).
        scp_max_iterations: SCP iterations for viscous friction.
        scp_tolerance: stop SCP when the relative duration change is below this.
        interval_tolerance: how far (fraction of the limit) torque and acceleration may exceed
            their limits *between* grid points. 0: the limits hold at both ends of every
            constant-acceleration interval, hence everywhere, but the plan is O(1/N)
            conservative where the binding limit varies along s. > 0: the limits are imposed at
            the interval midpoints with the averages of the interval-end path coefficients
            (second-order accurate durations; the exact midpoint torque can exceed the limit by
            O(ds^2), and by the Coulomb term where q' changes sign within the interval) and
            at the ends relaxed by this fraction. Default 5e-4 (dense torque ratio <= 1.0005).
        max_duration: a plan longer than this (s) is refused instead of sampled (its samples
            at the controller period would not fit in memory).
        torque_rate_limit: bound on |d tau_ff / dt| per joint, N m/s: one value for all joints
            or one per joint; 0 (or an empty tuple, the default) = no limit for that joint.
            Any positive entry switches the planner to the torque-rate SCP.
        torque_rate_max_iterations / torque_rate_tolerance: its iteration limit and the
            relative duration change it stops at.
    """

    grid_intervals: int = 1000
    sample_period: float = 0.001
    effort_scale: float = 1.0
    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    scp_max_iterations: int = 20
    scp_tolerance: float = 1e-9
    interval_tolerance: float = 5e-4
    max_duration: float = 600.0
    torque_rate_limit: tuple[float, ...] = ()
    torque_rate_max_iterations: int = 50
    torque_rate_tolerance: float = 1e-6

    def rate_limits(self, dof: int) -> np.ndarray | None:
        """Per-joint torque-rate limits (N m/s, inf = none) or None when no joint has one."""
        v = np.asarray(self.torque_rate_limit, float).ravel()
        if v.size == 0 or not np.any(v > 0):
            return None
        if v.size == 1:
            v = np.full(dof, v[0])
        if v.size != dof:
            raise ValueError(f"torque_rate_limit needs 1 or {dof} values (one per joint), got "
                             f"{v.size}")
        return np.where(v > 0, v, np.inf)

    def validate(self) -> None:
        if int(self.scp_max_iterations) != self.scp_max_iterations or self.scp_max_iterations < 1:
            raise ValueError(f"scp_max_iterations must be an integer >= 1, got "
                             f"{self.scp_max_iterations}")
        if not self.scp_tolerance > 0:
            raise ValueError(f"scp_tolerance must be > 0, got {self.scp_tolerance}")
        if int(self.grid_intervals) != self.grid_intervals or self.grid_intervals < 2:
            raise ValueError(f"grid_intervals must be an integer >= 2, got {self.grid_intervals}")
        if not self.sample_period > 0:
            raise ValueError(f"sample_period must be > 0 s, got {self.sample_period}")
        if not self.max_duration > 0:
            raise ValueError(f"max_duration must be > 0 s, got {self.max_duration}")
        if not (0.0 <= self.interval_tolerance <= 0.01):
            raise ValueError(f"interval_tolerance must be in [0, 0.01], got "
                             f"{self.interval_tolerance}")
        rate = np.asarray(self.torque_rate_limit, float).ravel()
        if not (np.all(np.isfinite(rate)) and np.all(rate >= 0)):
            raise ValueError(f"torque_rate_limit must be finite and >= 0 N m/s (0 = off), got "
                             f"{list(rate)}")
        if rate.size and np.any(rate > 0) and self.grid_intervals < 4:
            raise ValueError(f"the torque-rate limit needs grid_intervals >= 4, got "
                             f"{self.grid_intervals}")
        if int(self.torque_rate_max_iterations) != self.torque_rate_max_iterations or \
                self.torque_rate_max_iterations < 1:
            raise ValueError(f"torque_rate_max_iterations must be an integer >= 1, got "
                             f"{self.torque_rate_max_iterations}")
        if not self.torque_rate_tolerance > 0:
            raise ValueError(f"torque_rate_tolerance must be > 0, got {self.torque_rate_tolerance}")
        for name in ("effort_scale", "velocity_scale", "acceleration_scale"):
            v = getattr(self, name)
            if not (0 < v <= 10):
                raise ValueError(f"{name} must be in (0, 10], got {v}")


@dataclass
class PlanResult:
    """Result of :meth:`TimeOptimalPlanner.plan`.

    When ``ok``: ``law`` (time law on the grid), ``trajectory`` (samples at the sample period
    with feed-forward ``effort`` = T + alpha + friction, N m) and ``duration`` (s). Otherwise
    ``status`` is ``invalid_input`` or ``infeasible``, ``message`` says why and where
    (``failed_s`` = path coordinate), and there is no trajectory.
    """

    ok: bool
    status: str
    message: str
    _: KW_ONLY
    duration: float = float("nan")
    law: TimeLaw | None = None
    trajectory: SampledTrajectory | None = None
    coefficient_time_s: float = 0.0
    solve_time_s: float = 0.0
    scp_iterations: int = 0
    failed_s: float = float("nan")
    extras: dict = field(default_factory=dict)


class TimeOptimalPlanner:
    """Plans the time-optimal motion of ``robot`` along ``path``; re-plan with new alpha cheaply.

    The path dynamics coefficients are computed once per planner (they do not depend on alpha).
    """

    #: how the torque-rate subproblems are solved (:mod:`topt_planner.torque_rate`)
    rate_scp: type[RateSCP] = RateSCP

    def __init__(self, robot: RobotModel, path: JointPath, settings: PlannerSettings | None = None):
        self.robot = robot
        self.path = path
        self.settings = settings or PlannerSettings()
        self.settings.validate()
        if path.dof != robot.dof:
            raise ValueError(f"path has {path.dof} joints but robot '{robot.name}' has {robot.dof}")
        if path.joint_names is not None and tuple(path.joint_names) != robot.joint_names:
            raise ValueError(f"path joints {list(path.joint_names)} do not match robot "
                             f"'{robot.name}' joints {list(robot.joint_names)}")
        N = int(self.settings.grid_intervals)
        self.grid = np.linspace(0.0, 1.0, N + 1)
        self.ds = np.diff(self.grid)
        t0 = time.perf_counter()
        # Path dynamics at the grid points; stage k uses its two ends k and k+1.
        self.coef: PathCoefficients = path_coefficients(robot, path, self.grid)
        self._ends = (_take(self.coef, slice(0, N)), _take(self.coef, slice(1, N + 1)))
        # Midpoint coefficients by averaging the ends (O(ds^2), no extra dynamics evaluations).
        self._mid = replace(self._ends[0], **{
            f.name: 0.5 * (getattr(self._ends[0], f.name) + getattr(self._ends[1], f.name))
            for f in fields(self.coef)})
        lim = robot.limits
        velocity = lim.velocity * self.settings.velocity_scale
        mid = 0.5 * (self.grid[1:] + self.grid[:-1])
        self.b_max = node_velocity_bounds(self.coef.dq, path.dq(mid), velocity)
        self._static_rows = []
        if np.isfinite(lim.acceleration).any():
            acc = lim.acceleration * self.settings.acceleration_scale
            tol = self.settings.interval_tolerance
            self._static_rows += [acceleration_rows(pts, lam, self.ds, acc * (1.0 + tol),
                                                    robot.joint_names)
                                  for lam, pts in zip((0.0, 1.0), self._ends)]
            if tol > 0:
                self._static_rows.append(acceleration_rows(self._mid, 0.5, self.ds, acc,
                                                           robot.joint_names))
        self.rate_limit = self.settings.rate_limits(robot.dof)
        if self.rate_limit is not None:
            # The rate problem's grid: this grid with the first and last interval graded
            # geometrically (a jerk-limited start moves s by only ~ t^3), exact coefficients at
            # its nodes and interval midpoints.
            self.rate_grid = graded_grid(self.grid, RATE_GRADING)
            r_mid = 0.5 * (self.rate_grid[1:] + self.rate_grid[:-1])
            # Coulomb friction with the sign smoothed along the path (as sampled, see sample())
            self._rate_nodes, self._rate_mids = (
                replace(c, coulomb=robot.coulomb * smoothed_coulomb_sign(path, c.s))
                for c in (path_coefficients(robot, path, x) for x in (self.rate_grid, r_mid)))
            self._rate_b_max = node_velocity_bounds(self._rate_nodes.dq, path.dq(r_mid), velocity)
            self._rate_b_mid_max = velocity_bounds(self._rate_mids.dq, velocity)
        self.coefficient_time_s = time.perf_counter() - t0
        self._check_path_in_limits()

    def _check_path_in_limits(self) -> None:
        lim = self.robot.limits
        q = self.path.q(np.linspace(0, 1, max(2 * len(self.grid), 4001)))
        out = (q < lim.lower - 1e-9) | (q > lim.upper + 1e-9)
        self._position_error = ""
        if out.any():
            k, j = np.argwhere(out)[0]
            s = k / (q.shape[0] - 1)
            self._position_error = (
                f"path leaves the position limits of joint '{self.robot.joint_names[j]}' at "
                f"s={s:.3f} (q={q[k, j]:.4f} rad, limits [{lim.lower[j]:.4f}, {lim.upper[j]:.4f}])")

    def _alpha_grid(self, correction: PathCorrection | None) -> np.ndarray:
        if correction is None:
            return np.zeros_like(self.coef.g)
        if tuple(correction.joint_names) != self.robot.joint_names:
            raise CorrectionError(f"correction joints {list(correction.joint_names)} do not match "
                                  f"the robot's {list(self.robot.joint_names)}")
        return correction.at(self.grid)

    def rows(self, alpha: np.ndarray, b_bar: np.ndarray | None) -> StageRows:
        """All stage rows for alpha (``(N+1, n)`` N m at the grid) and the viscous linearization
        point ``b_bar`` (``(N+1,)`` sd^2 at the grid, None = no viscous term)."""
        shape = self.coef.g.shape
        if np.shape(alpha) != shape or (b_bar is not None and np.shape(b_bar) != shape[:1]):
            raise ValueError(f"rows() needs alpha {shape} and b_bar ({shape[0]},) at the "
                             f"{shape[0]} grid points, got {np.shape(alpha)} and "
                             f"{None if b_bar is None else np.shape(b_bar)}")
        effort = self.robot.limits.effort * self.settings.effort_scale
        names = self.robot.joint_names
        tol = self.settings.interval_tolerance
        parts = [torque_rows(pts, lam, self.ds, effort * (1.0 + tol), alpha[sl], names,
                             None if b_bar is None else b_bar[sl])
                 for lam, pts, sl in zip((0.0, 1.0), self._ends, (slice(0, -1), slice(1, None)))]
        if tol > 0:
            a_mid = 0.5 * (alpha[:-1] + alpha[1:])
            b_mid = None if b_bar is None else 0.5 * (b_bar[:-1] + b_bar[1:])
            parts.append(torque_rows(self._mid, 0.5, self.ds, effort, a_mid, names, b_mid))
        return StageRows.stack([*parts, *self._static_rows])

    def plan(self, correction: PathCorrection | None = None, sample: bool = True) -> PlanResult:
        """Solve the time-optimal problem with ``T + alpha`` (``correction``; None means alpha = 0).

        With viscous friction, sequential convex programming: the first solve drops the viscous
        term, each further one linearizes it around the previous profile, until the duration
        changes by less than ``scp_tolerance`` (relative); ``scp_iterations`` and
        ``extras["scp_durations"]`` report the iterations. ``sample=False`` skips resampling at
        the sample period (``trajectory`` is then None).
        """
        if self._position_error:
            return PlanResult(False, "invalid_input", self._position_error)
        try:
            alpha = self._alpha_grid(correction)
        except CorrectionError as e:
            return PlanResult(False, "invalid_input", f"rejected correction: {e}")
        t0 = time.perf_counter()
        viscous = bool(np.any(self.coef.viscous))
        b_bar = None
        law = None
        history: list[float] = []
        max_it = self.settings.scp_max_iterations if viscous else 1
        converged = not viscous
        for it in range(1, max_it + 1):
            res = solve_reachability(self.rows(alpha, b_bar), self.b_max, self.ds)
            if not res.ok:
                k = res.stage
                s_fail = float(0.5 * (self.grid[k] + self.grid[k + 1])) if k >= 0 else float("nan")
                where = f" at s={s_fail:.4f}" if k >= 0 else ""
                return PlanResult(False, "infeasible", f"infeasible{where}: {res.message}",
                                  coefficient_time_s=self.coefficient_time_s,
                                  solve_time_s=time.perf_counter() - t0,
                                  scp_iterations=it, failed_s=s_fail)
            try:
                law = TimeLaw.from_profile(self.grid, res.b)
            except ValueError as e:  # b = 0 on both ends of an interval: the motion stops there
                return PlanResult(False, "infeasible", f"infeasible: the path cannot be "
                                  f"traversed without stopping ({e})",
                                  coefficient_time_s=self.coefficient_time_s,
                                  solve_time_s=time.perf_counter() - t0, scp_iterations=it)
            history.append(law.duration)
            b_bar = res.b
            if len(history) >= 2 and abs(history[-2] - history[-1]) <= \
                    self.settings.scp_tolerance * history[-1]:
                converged = True
                break
        if converged and self.rate_limit is not None:
            return self._plan_rate_limited(correction, b_bar, history, t0, sample)
        solve_time = time.perf_counter() - t0
        if not converged:
            return PlanResult(False, "not_converged",
                              f"viscous-friction SCP did not converge in {max_it} iterations "
                              f"(durations {', '.join(f'{d:.6f}' for d in history[-3:])} s)",
                              coefficient_time_s=self.coefficient_time_s,
                              solve_time_s=solve_time, scp_iterations=max_it,
                              extras={"scp_durations": history})
        if law.duration > self.settings.max_duration:
            return PlanResult(False, "infeasible",
                              f"planned duration {law.duration:.6g} s exceeds max_duration "
                              f"{self.settings.max_duration:g} s (almost no torque margin left?)",
                              duration=law.duration, law=law,
                              coefficient_time_s=self.coefficient_time_s,
                              solve_time_s=solve_time, scp_iterations=len(history),
                              extras={"scp_durations": history})
        traj = self.sample(law, correction) if sample else None
        return PlanResult(True, "ok", "solved", duration=law.duration, law=law, trajectory=traj,
                          coefficient_time_s=self.coefficient_time_s, solve_time_s=solve_time,
                          scp_iterations=len(history), extras={"scp_durations": history})

    def rate_problem(self, correction: PathCorrection | None = None) -> RateProblem:
        """The torque-rate problem on :attr:`rate_grid` for ``correction`` (None = alpha 0)."""
        lim = self.robot.limits
        g = self.rate_grid
        mid = 0.5 * (g[1:] + g[:-1])
        shape = self._rate_nodes.g.shape
        a_nodes = np.zeros(shape) if correction is None else correction.at(g)
        a_mids = np.zeros((shape[0] - 1, shape[1])) if correction is None else correction.at(mid)
        return RateProblem(
            s=g, nodes=self._rate_nodes, mids=self._rate_mids, alpha_nodes=a_nodes,
            alpha_mids=a_mids, effort=lim.effort * self.settings.effort_scale,
            acceleration=lim.acceleration * self.settings.acceleration_scale,
            rate=self.rate_limit, b_max=self._rate_b_max, b_mid_max=self._rate_b_mid_max,
            joint_names=self.robot.joint_names, tolerance=self.settings.interval_tolerance)

    def _plan_rate_limited(self, correction, b_start, history, t0, sample) -> PlanResult:
        """Second stage of :meth:`plan`: the torque-rate SCP from the reachability profile."""
        problem = self.rate_problem(correction)
        b_start = np.interp(self.rate_grid, self.grid, b_start)
        st = self.settings
        res = solve_torque_rate(problem, b_start, st.torque_rate_max_iterations,
                                st.torque_rate_tolerance, self.rate_scp)
        extras = {"scp_durations": history, "unlimited_duration": history[-1],
                  "rate_durations": res.durations, "rate_converged": res.converged,
                  "rate_info": res.info}
        if not res.ok:
            return PlanResult(False, "infeasible", f"infeasible: {res.message}",
                              coefficient_time_s=self.coefficient_time_s,
                              solve_time_s=time.perf_counter() - t0,
                              scp_iterations=res.iterations, failed_s=res.failed_s,
                              extras=extras)
        law = SmoothTimeLaw.from_nodes(self.rate_grid, res.b, res.a)
        solve_time = time.perf_counter() - t0
        if law.duration > st.max_duration:
            return PlanResult(False, "infeasible",
                              f"planned duration {law.duration:.6g} s exceeds max_duration "
                              f"{st.max_duration:g} s (torque-rate limit too tight?)",
                              duration=law.duration, law=law, trajectory=None,
                              coefficient_time_s=self.coefficient_time_s, solve_time_s=solve_time,
                              scp_iterations=res.iterations, extras=extras)
        traj = self.sample(law, correction) if sample else None
        return PlanResult(True, "ok", "solved", duration=law.duration, law=law, trajectory=traj,
                          coefficient_time_s=self.coefficient_time_s, solve_time_s=solve_time,
                          scp_iterations=res.iterations, extras=extras)

    def sample(self, law: TimeLaw | SmoothTimeLaw, correction: PathCorrection | None,
               period: float | None = None) -> SampledTrajectory:
        """Sample a time law every ``period`` s (default: settings) with feed-forward torque (for
        a :class:`SmoothTimeLaw` with the path-smoothed Coulomb sign, as planned)."""
        t, s, q, qd, qdd = sample_path_motion(self.path, law, period or self.settings.sample_period)
        effort = self.robot.inverse_dynamics(q, qd, qdd,
                                             feed_forward_coulomb_sign(law, self.path, s))
        if correction is not None:
            effort = effort + correction.at(s)
        return SampledTrajectory(t=t, s=s, q=q, qd=qd, qdd=qdd, effort=effort)
