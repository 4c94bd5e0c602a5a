"""The plan of one learning iteration: nominal + identified parameters + alpha, safe-start limits.

:class:`IterationPlanner` is what the planner node and the offline loop call for iteration i
with the correction alpha_(i-1) and (hybrid mode) the parameters identified after run i-1. The
identified parameters change the model (``ParametricCorrection.apply``), hence the path-dynamics
coefficients; the reachability solver is unchanged.

**Safe start** (``experiment.safe_start: true``): iteration i < len(schedule) plans with its
limits scaled down, effort by ``experiment.safe_start_effort[i]`` and velocity and acceleration
by ``experiment.safe_start_velocity[i]`` (fractions of ``planner.*_scale``); from then on the
full limits. The first run is slow and uses a fraction of the torque, so a plant heavier and more
frictional than the model (payload, friction, rotor inertia) still stays inside its limits and
the PD controller tracks it; its data identify the mismatch (hybrid) before the limits rise.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from robot_path.parametric import ParametricCorrection
from robot_path.params import ParamsError, ParamSpec, get
from robot_path.path import JointPath
from robot_path.path_correction import PathCorrection
from robot_path.robot_model import RobotModel

from topt_planner.planner import PlannerSettings, PlanResult, TimeOptimalPlanner

SAFE_START_PARAMS = (
    ParamSpec("experiment.safe_start", False,
              "plan the first runs with scaled-down limits (schedule below)"),
    ParamSpec("experiment.safe_start_effort", [0.8, 0.9],
              "safe start: torque-limit fraction for iterations 0, 1, ... (1 after the list)"),
    ParamSpec("experiment.safe_start_velocity", [0.25, 0.85],
              "safe start: velocity/acceleration-limit fraction for iterations 0, 1, ..."),
)


@dataclass(frozen=True)
class SafeStart:
    """Limit fractions of the first iterations (dimensionless, in (0, 1])."""

    effort: tuple[float, ...]
    velocity: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("effort", "velocity"):
            v = tuple(float(x) for x in getattr(self, name))
            bad = [x for x in v if not 0 < x <= 1]
            if bad:
                raise ValueError(f"safe-start {name} fractions must be in (0, 1], got {bad}")
            object.__setattr__(self, name, v)

    def scales(self, iteration: int) -> tuple[float, float]:
        """(effort, velocity) fractions for ``iteration``."""
        e = self.effort[iteration] if iteration < len(self.effort) else 1.0
        v = self.velocity[iteration] if iteration < len(self.velocity) else 1.0
        return e, v


def safe_start_from_params(params: dict[str, Any]) -> SafeStart | None:
    """The scenario's :class:`SafeStart` (None when ``experiment.safe_start`` is false)."""
    spec = {s.name: s for s in SAFE_START_PARAMS}
    if not get(params, spec["experiment.safe_start"]):
        return None
    try:
        return SafeStart(tuple(get(params, spec["experiment.safe_start_effort"])),
                         tuple(get(params, spec["experiment.safe_start_velocity"])))
    except ValueError as e:
        raise ParamsError(f"experiment.safe_start: {e}") from None


class IterationPlanner:
    """Plans iteration i with alpha and the identified parameters; rebuilds the coefficients only
    when the model or the limits change."""

    def __init__(self, robot: RobotModel, path: JointPath, settings: PlannerSettings,
                 safe_start: SafeStart | None = None) -> None:
        self.robot = robot
        self.path = path
        self.settings = settings
        self.safe_start = safe_start
        self.planner = TimeOptimalPlanner(robot, path, settings)
        self._key: tuple = (None, 1.0, 1.0)  # (identified parameters, effort, velocity fraction)

    def settings_for(self, iteration: int) -> PlannerSettings:
        """Settings of ``iteration`` (safe-start fractions applied)."""
        if self.safe_start is None:
            return self.settings
        e, v = self.safe_start.scales(iteration)
        s = self.settings
        return replace(s, effort_scale=s.effort_scale * e, velocity_scale=s.velocity_scale * v,
                       acceleration_scale=s.acceleration_scale * v)

    def planner_for(self, iteration: int, parametric: ParametricCorrection | None
                    ) -> TimeOptimalPlanner:
        scales = (1.0, 1.0) if self.safe_start is None else self.safe_start.scales(iteration)
        key = (None if parametric is None else (parametric.iteration,
                                                parametric.vector().tobytes()), *scales)
        if key != self._key:
            robot = self.robot if parametric is None else parametric.apply(self.robot)
            self.planner = TimeOptimalPlanner(robot, self.path, self.settings_for(iteration))
            self._key = key
        return self.planner

    def plan(self, iteration: int, correction: PathCorrection | None,
             parametric: ParametricCorrection | None = None) -> PlanResult:
        """Plan ``iteration`` with ``correction`` (alpha) and ``parametric`` (None: nominal)."""
        try:
            planner = self.planner_for(iteration, parametric)
        except ValueError as e:
            return PlanResult(False, "invalid_input", f"rejected identified parameters: {e}")
        return planner.plan(correction)
