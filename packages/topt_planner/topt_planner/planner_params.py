"""Planner parameters (``planner.*``): the planner's, converted to :class:`PlannerSettings`, and
the node's."""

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
)


#: the node's own parameters (:mod:`topt_planner.planner_node`)
NODE_PARAMS = (
    ParamSpec("planner.start_delay", 0.5,
              "time from publishing a reference to its start (header.stamp), s"),
    ParamSpec("planner.wait_for_subscribers", 1,
              "subscriber nodes the reference topic needs before iteration 0 is published"),
    ParamSpec("planner.max_iterations", 0,
              "iterations planned and published at most (0: no limit)"),
    ParamSpec("planner.wait_for_nodes", "",
              "comma-separated node names whose reference subscriptions must be matched before "
              "the first reference ('' = none)"),
    ParamSpec("planner.recovery_wait", 1.0,
              "wall time after the start gate opens to take a held correction and resume, s"),
    ParamSpec("planner.state_file", "",
              "file the last correction planned from is kept in and resumed from ('' = none)"),
    ParamSpec("planner.retry_timeout", 10.0,
              "wall time after a reference's expected end without its correction before it is "
              "published again, s (0: never)"),
)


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
