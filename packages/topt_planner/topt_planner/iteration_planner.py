"""The plan of one learning iteration: nominal + identified parameters + alpha, safe-start limits.

:class:`IterationPlanner` is what the planner node and the offline loop call for iteration i
with the correction alpha_(i-1) and (hybrid mode) the parameters identified after run i-1. The
identified parameters change the model (``ParametricCorrection.apply``), hence the path-dynamics
coefficients; the reachability solver is unchanged.

**Safe start** (``experiment.safe_start: true``): the k-th moving run, k < len(schedule), plans
with its limits scaled down, effort by the k-th effort fraction and velocity and acceleration by
``experiment.safe_start_velocity[k]`` (fractions of ``planner.*_scale``); from then on the full
limits. A slow run keeps the dynamic torque small, so a plant heavier and more frictional than
the model (payload, friction, rotor inertia) still stays inside its limits.

A slow run does not remove the *static* error, though: an unknown payload's weight makes the arm
sag by (gravity torque) / kp wherever the path holds it out. So in hybrid mode (the learner
identifies) iteration 0 is a **hold**: the reference stays at the path start for
``experiment.safe_start_hold`` seconds with the nominal model's holding torque as feed-forward.
The arm sags there (at the start pose only), and the measured holding torques identify the
payload's mass and the COM components that pose excites. The moving runs follow from iteration 1
with the identified model, effort fractions ``experiment.safe_start_hold_effort`` (the model now
holds the payload, so the slow run may use most of the torque) and the same velocity fractions.
In alpha mode there is no hold (alpha is a function of the path coordinate; a hold teaches it
nothing) and the moving runs use ``experiment.safe_start_effort`` from iteration 0.

**Model margin** (``margin``, N m per joint; from ``planner.model_margin`` standard deviations of
a robot model file's prediction, ``ilc_experiment.robot_model_file.torque_margin``): while no
correction alpha is known for the path (iteration 0 of a path the model has not seen), the plan
keeps that much torque off each joint's planned limit (``effort_scale * effort - margin``, at
least 10 % of the limit): the torque the identified model cannot predict there then stays inside
the limits. Once alpha has measured the path, the plan uses the full limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import MODE_PARAMS, ParametricCorrection
from robot_path.params import ParamsError, ParamSpec, get
from robot_path.path import JointPath
from robot_path.path_correction import PathCorrection
from robot_path.robot_model import RobotModel
from robot_path.time_law import SampledTrajectory

from topt_planner.plan_checks import correction_problem, reference_problem
from topt_planner.planner import PlannerSettings, PlanResult, TimeOptimalPlanner

SAFE_START_PARAMS = (
    ParamSpec("experiment.safe_start", False,
              "plan the first runs with scaled-down limits (schedule below)"),
    ParamSpec("experiment.safe_start_effort", [0.8, 0.9],
              "safe start: torque-limit fraction of moving runs 0, 1, ... (1 after the list)"),
    ParamSpec("experiment.safe_start_velocity", [0.25, 0.85],
              "safe start: velocity/acceleration-limit fraction of moving runs 0, 1, ..."),
    ParamSpec("experiment.safe_start_hold", 2.0,
              "safe start, hybrid: iteration 0 holds the path start this long, s (0: no hold)"),
    ParamSpec("experiment.safe_start_hold_effort", [0.9, 0.85],
              "safe start after a hold: torque-limit fraction of moving runs 0, 1, ..."),
)


@dataclass(frozen=True)
class SafeStart:
    """Limit fractions of the first moving runs (dimensionless, in (0, 1]) and the hold (s).

    ``hold`` > 0: iteration 0 holds the path start for ``hold`` seconds and the moving runs
    (whose fractions ``effort[k]``, ``velocity[k]`` are) start at iteration 1.
    """

    effort: tuple[float, ...]
    velocity: tuple[float, ...]
    hold: float = 0.0

    def __post_init__(self) -> None:
        for name in ("effort", "velocity"):
            v = tuple(float(x) for x in getattr(self, name))
            bad = [x for x in v if not 0 < x <= 1]
            if bad:
                raise ValueError(f"safe-start {name} fractions must be in (0, 1], got {bad}")
            object.__setattr__(self, name, v)
        hold = float(self.hold)
        if not (np.isfinite(hold) and hold >= 0):
            raise ValueError(f"safe-start hold must be finite and >= 0 s, got {self.hold}")
        object.__setattr__(self, "hold", hold)

    def holds(self, iteration: int) -> bool:
        """Whether ``iteration`` is the hold at the path start."""
        return self.hold > 0 and iteration == 0

    def scales(self, iteration: int) -> tuple[float, float]:
        """(effort, velocity) fractions for ``iteration`` (those of the first moving run for
        the hold, which does not plan)."""
        k = max(0, iteration - (1 if self.hold > 0 else 0))
        e = self.effort[k] if k < len(self.effort) else 1.0
        v = self.velocity[k] if k < len(self.velocity) else 1.0
        return e, v


def safe_start_from_params(params: dict[str, Any]) -> SafeStart | None:
    """The scenario's :class:`SafeStart` (None when ``experiment.safe_start`` is false); the
    hold (and its effort schedule) only in hybrid mode (``learner.mode``)."""
    spec = {s.name: s for s in (*SAFE_START_PARAMS, *MODE_PARAMS)}
    if not get(params, spec["experiment.safe_start"]):
        return None
    hybrid = get(params, spec["learner.mode"]) == "hybrid"
    hold = float(get(params, spec["experiment.safe_start_hold"])) if hybrid else 0.0
    effort = spec["experiment.safe_start_hold_effort" if hold > 0
                  else "experiment.safe_start_effort"]
    try:
        return SafeStart(tuple(get(params, effort)),
                         tuple(get(params, spec["experiment.safe_start_velocity"])), hold)
    except ValueError as e:
        raise ParamsError(f"experiment.safe_start: {e}") from None


class IterationPlanner:
    """Plans iteration i with alpha and the identified parameters; rebuilds the coefficients only
    when the model or the limits change."""

    def __init__(self, robot: RobotModel, path: JointPath, settings: PlannerSettings,
                 safe_start: SafeStart | None = None, margin: np.ndarray | None = None) -> None:
        self.robot = robot
        self.path = path
        self.settings = settings
        self.safe_start = safe_start
        self.margin = None if margin is None else np.asarray(margin, float)
        if self.margin is not None and (self.margin.shape != (robot.dof,)
                                        or not (self.margin >= 0).all()):
            raise ValueError(f"model margin must be {robot.dof} torques >= 0 N m, got "
                             f"{self.margin.tolist()}")
        self.planner = TimeOptimalPlanner(robot, path, settings)
        # (identified parameters, effort, velocity fraction, margin on)
        self._key: tuple = (None, 1.0, 1.0, False)

    def with_margin(self, robot: RobotModel) -> RobotModel:
        """``robot`` with its torque limits lowered by the margin (see the module docstring)."""
        lim = robot.limits
        scale = self.settings.effort_scale
        effort = np.maximum(lim.effort - self.margin / scale, 0.1 * lim.effort)
        return RobotModel(robot.name, robot.model, replace(lim, effort=effort),
                          coulomb=robot.coulomb, viscous=robot.viscous,
                          description=robot.description, locked=dict(robot.locked))

    def settings_for(self, iteration: int) -> PlannerSettings:
        """Settings of ``iteration`` (safe-start fractions applied)."""
        if self.safe_start is None:
            return self.settings
        e, v = self.safe_start.scales(iteration)
        s = self.settings
        return replace(s, effort_scale=s.effort_scale * e, velocity_scale=s.velocity_scale * v,
                       acceleration_scale=s.acceleration_scale * v)

    def planner_for(self, iteration: int, parametric: ParametricCorrection | None,
                    margin: bool = False) -> TimeOptimalPlanner:
        scales = (1.0, 1.0) if self.safe_start is None else self.safe_start.scales(iteration)
        margin = margin and self.margin is not None and bool(self.margin.any())
        key = (None if parametric is None else (parametric.iteration,
                                                parametric.vector().tobytes()), *scales, margin)
        if key != self._key:
            robot = self.model_for(parametric)
            if margin:
                robot = self.with_margin(robot)
            self.planner = TimeOptimalPlanner(robot, self.path, self.settings_for(iteration))
            self._key = key
        return self.planner

    def plan(self, iteration: int, correction: PathCorrection | None,
             parametric: ParametricCorrection | None = None) -> PlanResult:
        """Plan ``iteration`` with ``correction`` (alpha) and ``parametric`` (None: nominal);
        the safe start's hold (:meth:`hold`) for its iteration 0. A correction that fails
        :func:`~topt_planner.plan_checks.correction_problem` is not planned with, and a plan
        whose reference fails :func:`~topt_planner.plan_checks.reference_problem` on the model
        it was planned with comes back refused (``invalid_input`` / ``invalid_reference``)."""
        problem = correction_problem(correction, parametric, self.robot)
        if problem:
            return PlanResult(False, "invalid_input", f"rejected model correction: {problem}")
        try:
            if self.safe_start is not None and self.safe_start.holds(iteration):
                result = self.hold(self.safe_start.hold, correction, parametric)
                robot = self.model_for(parametric)
            else:
                planner = self.planner_for(iteration, parametric, margin=correction is None)
                result, robot = planner.plan(correction), planner.robot
        except ValueError as e:
            return PlanResult(False, "invalid_input", f"rejected identified parameters: {e}")
        if result.ok:
            problem = reference_problem(result.trajectory, robot)
            if problem:
                return replace(result, ok=False, status="invalid_reference",
                               message=f"planned reference refused: {problem}",
                               trajectory=None)
        return result

    def plan_step(self, iteration: int, step: ModelCorrection | None
                  ) -> tuple[PlanResult | Exception, float]:
        """:meth:`plan` of ``iteration`` from one learning step (None: nominal, alpha = 0) and
        its wall time, s (the call, as the offline mode measures it); an exception it raises
        is returned: a solver failure never takes a node down."""
        t0 = time.perf_counter()
        try:
            result = self.plan(iteration, step and step.alpha, step and step.identified)
        except Exception as e:
            result = e
        return result, time.perf_counter() - t0

    def model_for(self, parametric: ParametricCorrection | None) -> RobotModel:
        """The model planned with: nominal, or with the identified parameters."""
        return self.robot if parametric is None else parametric.apply(self.robot)

    def hold(self, duration: float, correction: PathCorrection | None = None,
             parametric: ParametricCorrection | None = None) -> PlanResult:
        """A reference that stays at the path start (s = 0) for ``duration`` s, sampled at the
        sample period, with the model's holding torque (+ alpha(0)) as feed-forward, N m."""
        robot = self.model_for(parametric)
        dt = self.settings.sample_period
        t = np.minimum(np.arange(int(np.ceil(duration / dt - 1e-9)) + 1) * dt, duration)
        s = np.zeros(t.size)
        q = np.repeat(self.path.q(s[:1]), t.size, axis=0)
        zero = np.zeros_like(q)
        effort = robot.inverse_dynamics(q, zero, zero)
        if correction is not None:
            effort = effort + correction.at(s)
        traj = SampledTrajectory(t=t, s=s, q=q, qd=zero, qdd=zero.copy(), effort=effort)
        return PlanResult(True, "ok", f"safe start: hold at the path start for {duration:g} s",
                          duration=float(t[-1]), trajectory=traj, extras={"hold": True})
