"""Planner parameters (``planner.*``) and their conversion to :class:`PlannerSettings`."""

from __future__ import annotations

from typing import Any

from robot_path.params import ParamsError, ParamSpec, controller_period, get

from topt_planner.planner import PlannerSettings

PLANNER_PARAMS = (
    ParamSpec("planner.grid_intervals", 1000, "number N of path grid intervals"),
    ParamSpec("planner.effort_scale", 1.0, "fraction of the datasheet torque limits to plan with"),
    ParamSpec("planner.velocity_scale", 1.0, "fraction of the datasheet velocity limits"),
    ParamSpec("planner.acceleration_scale", 1.0, "fraction of the acceleration limits"),
    ParamSpec("planner.scp_max_iterations", 20, "SCP iterations for viscous friction"),
    ParamSpec("planner.interval_tolerance", 5e-4,
              "torque/acceleration overshoot allowed between grid points (0: none, slower)"),
    ParamSpec("planner.max_duration", 600.0, "longest plan accepted, s"),
    ParamSpec("planner.torque_rate_limit", [0.0],
              "bound on the feed-forward torque rate, N m/s (per joint or one value; 0: off)"),
    ParamSpec("planner.model_margin", 0.0,
              "planning from a robot model file: torque kept off the limits on a path without "
              "alpha yet, in standard deviations of the model's torque prediction"),
)


def model_margin_sigmas(params: dict[str, Any]) -> float:
    """``planner.model_margin`` (standard deviations, >= 0)."""
    k = float(get(params, {s.name: s for s in PLANNER_PARAMS}["planner.model_margin"]))
    if not (k >= 0 and k < float("inf")):
        raise ParamsError(f"planner.model_margin must be a finite number >= 0 of standard "
                          f"deviations, got {k}")
    return k


def planner_settings_from_params(params: dict[str, Any]) -> PlannerSettings:
    """PlannerSettings from flat scenario parameters (sample period = controller period)."""
    spec = {s.name: s for s in PLANNER_PARAMS}
    settings = PlannerSettings(
        grid_intervals=int(get(params, spec["planner.grid_intervals"])),
        sample_period=controller_period(params),
        effort_scale=float(get(params, spec["planner.effort_scale"])),
        velocity_scale=float(get(params, spec["planner.velocity_scale"])),
        acceleration_scale=float(get(params, spec["planner.acceleration_scale"])),
        scp_max_iterations=int(get(params, spec["planner.scp_max_iterations"])),
        interval_tolerance=float(get(params, spec["planner.interval_tolerance"])),
        max_duration=float(get(params, spec["planner.max_duration"])),
        torque_rate_limit=tuple(get(params, spec["planner.torque_rate_limit"])),
    )
    try:
        settings.validate()
    except ValueError as e:
        raise ParamsError(str(e)) from None
    return settings
