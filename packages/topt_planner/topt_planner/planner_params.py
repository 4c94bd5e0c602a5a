"""Planner parameters (``planner.*``): the planner's, converted to :class:`PlannerSettings`, and
the node's."""

from __future__ import annotations

from typing import Any

from robot_path.parametric import LEARNER_MODES, MODE_PARAMS
from robot_path.params import (
    ROBOT_PATH_PARAMS,
    ParamsError,
    ParamSpec,
    controller_period,
    get,
    path_from_params,
    robot_from_params,
    scenario_name,
)

from topt_planner.iteration_planner import (
    SAFE_START_PARAMS,
    IterationPlanner,
    safe_start_from_params,
)
from topt_planner.outgoing_reference import FEEDFORWARD_MODES, OutgoingSettings
from topt_planner.planner import PlannerSettings
from topt_planner.planner_protocol import ProtocolSettings

COMMAND_INTERFACES = ("effort", "position")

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
    ParamSpec("planner.feedforward", "full",
              "effort field of the references: full (inverse dynamics of the corrected model + "
              "alpha), without_gravity (that minus g(q): the drive adds gravity) or none (no "
              "effort field)"),
    ParamSpec("planner.approach_scale", 0.8,
              "approach moves stay within this fraction of the velocity, acceleration and "
              "motion-torque limits, (0, 1]"),
    ParamSpec("planner.reference_rate_hz", 0.0,
              "points per second of a published reference (the last at the end, at rest); "
              "0: one per controller period"),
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


#: every parameter the node declares
NODE_SPECS = (*ROBOT_PATH_PARAMS, *PLANNER_PARAMS, *NODE_PARAMS, *MODE_PARAMS, *SAFE_START_PARAMS)


def iteration_planner_from_params(params: dict[str, Any]) -> IterationPlanner:
    """The scenario's robot, path, settings and safe start as an :class:`IterationPlanner`."""
    robot = robot_from_params(params)
    return IterationPlanner(robot, path_from_params(params, robot),
                            planner_settings_from_params(params), safe_start_from_params(params))


def outgoing_settings_from_params(params: dict[str, Any]) -> OutgoingSettings:
    """How references go out (``planner.feedforward``, ``planner.reference_rate_hz``,
    ``planner.approach_scale``), checked against the drive: a position interface takes no
    effort field, and a drive that compensates gravity must not get it in a full
    feed-forward."""
    spec = {s.name: s for s in (*ROBOT_PATH_PARAMS, *NODE_PARAMS)}
    feedforward = get(params, spec["planner.feedforward"])
    interface = get(params, spec["controller.command_interface"])
    if interface not in COMMAND_INTERFACES:
        raise ParamsError(f"controller.command_interface must be one of "
                          f"{list(COMMAND_INTERFACES)}, got '{interface}'")
    if feedforward not in FEEDFORWARD_MODES:
        raise ParamsError(f"planner.feedforward must be one of {list(FEEDFORWARD_MODES)}, got "
                          f"'{feedforward}'")
    if interface == "position" and feedforward != "none":
        raise ParamsError(f"planner.feedforward must be none with controller.command_interface "
                          f"position (a position interface rejects effort fields), got "
                          f"'{feedforward}'")
    if get(params, spec["controller.gravity_compensation"]) and feedforward == "full":
        raise ParamsError("planner.feedforward full with controller.gravity_compensation true "
                          "counts gravity twice: use without_gravity (or none)")
    settings = OutgoingSettings(feedforward=feedforward,
                                rate_hz=float(get(params, spec["planner.reference_rate_hz"])),
                                period=controller_period(params),
                                approach_scale=float(get(params, spec["planner.approach_scale"])))
    problem = settings.problem()
    if problem:
        raise ParamsError(problem)
    return settings


def protocol_settings_from_params(params: dict[str, Any]) -> ProtocolSettings:
    """The node's :class:`ProtocolSettings` (``planner.*`` of :data:`NODE_PARAMS`,
    ``learner.mode``, the start check of ``sim.teleport_to_start`` and
    ``experiment.start_tolerance``)."""
    spec = {s.name: s for s in (*NODE_PARAMS, *MODE_PARAMS, *PLANNER_PARAMS,
                                *ROBOT_PATH_PARAMS)}
    mode = get(params, spec["learner.mode"])
    if mode not in LEARNER_MODES:
        raise ParamsError(f"learner.mode must be one of {list(LEARNER_MODES)}, got '{mode}'")
    tolerance = float(get(params, spec["experiment.start_tolerance"]))
    if not tolerance > 0:
        raise ParamsError(f"experiment.start_tolerance must be > 0 rad, got {tolerance}")
    return ProtocolSettings(
        start_delay=float(get(params, spec["planner.start_delay"])),
        recovery_wait=max(0.0, float(get(params, spec["planner.recovery_wait"]))),
        retry_timeout=float(get(params, spec["planner.retry_timeout"])),
        max_iterations=int(get(params, spec["planner.max_iterations"])),
        hybrid=mode == "hybrid",
        report_values={"grid_intervals": int(get(params, spec["planner.grid_intervals"])),
                       "scenario": scenario_name(params)},
        outgoing=outgoing_settings_from_params(params),
        start_check=not get(params, spec["sim.teleport_to_start"]),
        start_tolerance=tolerance,
        effort_scale=tuple(get(params, spec["robot.effort_scale"])))
