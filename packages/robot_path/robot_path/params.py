"""Scenario parameters: one ROS 2 params YAML per scenario, read by the nodes and the offline mode.

A scenario file is a normal ``--params-file`` (``/**: ros__parameters: {...}``, nested mappings
become dotted names such as ``robot.description``). Nodes declare the parameters they use (with
descriptors, from :class:`ParamSpec` lists) and ROS fills them from the file; the offline mode reads
the same file with :func:`load_params_file`. Both turn the flat dict into typed configs with the
same ``*_from_params`` functions, so there is one parser.

Shared parameters (robot and path)::

    robot.description   shipped robot name (ur5e, panda, planar2) or MJCF/URDF path
    robot.limits        limits YAML path ('' = the shipped/adjacent limits.yaml)
    robot.joints        controlled joints ('' = every movable joint; the others are locked)
    robot.locked_positions  positions of the locked joints (rad or m)
    path.waypoints      waypoints, row-major flat list, n values per waypoint (rad)
    scenario.name       name used in logs and recordings
    controller.rate_hz  joint controller rate, Hz (the reference is sampled at its period)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from robot_path.description import parse_joint_list
from robot_path.path import JointPath, PathError
from robot_path.robot_model import RobotModel, load_robot


class ParamsError(ValueError):
    """A scenario parameter is missing or invalid."""


@dataclass(frozen=True)
class ParamSpec:
    """A declared parameter: dotted ``name``, ``default`` (its type is the ROS type),
    description."""

    name: str
    default: Any
    description: str


ROBOT_PATH_PARAMS = (
    ParamSpec("scenario.name", "unnamed", "scenario name for logs and recordings"),
    ParamSpec("robot.description", "planar2", "shipped robot name or MJCF/URDF path"),
    ParamSpec("robot.limits", "", "datasheet limits YAML ('' = shipped or adjacent limits.yaml)"),
    ParamSpec("robot.joints", "",
              "controlled joints, comma/space separated ('' = all movable; others locked)"),
    ParamSpec("robot.locked_positions", [0.0],
              "positions of the locked joints, rad or m (one value, or one per locked joint)"),
    ParamSpec("path.waypoints", [0.0, 0.0, 1.0, 1.0],
              "path waypoints, rad, row-major: n values per waypoint"),
    ParamSpec("controller.rate_hz", 1000.0, "joint controller rate = reference sample rate, Hz"),
    ParamSpec("controller.command_interface", "effort",
              "what the joint controller commands, as a JointTrajectoryController claims it: "
              "effort (torque = feed-forward + PD) or position (the drive's own position servo; "
              "no effort field may be sent)"),
    ParamSpec("controller.gravity_compensation", False,
              "the drive adds g(q) to every torque command itself (Franka, UR torque mode)"),
    ParamSpec("robot.effort_scale", [1.0],
              "N m per published joint_states effort unit, per joint or one value (1: N m)"),
    ParamSpec("sim.teleport_to_start", False,
              "true: each run starts with the plant reset to the path start at rest (fast "
              "studies); false: the arm stays where the last motion left it and an approach "
              "move brings it to the path start"),
    ParamSpec("experiment.start_tolerance", 0.01,
              "a learning run starts only with the arm at rest within this of the path start, "
              "rad (every joint)"),
)


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> dotted keys (ROS 2 params-file semantics)."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def load_params_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Flat parameters of a ROS 2 params file: ``/**`` first, then ``node_name``'s section."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ParamsError(f"{path}{where}: not valid YAML ({problem})") from None
    if not isinstance(data, dict):
        raise ParamsError(f"{path}: not a ROS 2 params file (top level must be a mapping)")
    out: dict[str, Any] = {}
    sections = ["/**"] + ([node_name, f"/{node_name}"] if node_name else [])
    for sec in sections:
        body = data.get(sec)
        if body is None:
            continue
        params = body.get("ros__parameters") if isinstance(body, dict) else None
        if not isinstance(params, dict):
            raise ParamsError(f"{path}: section '{sec}' has no ros__parameters mapping")
        out.update(flatten(params))
    if not out:
        raise ParamsError(f"{path}: no '/**: ros__parameters:' section")
    return out


def get(params: dict[str, Any], spec: ParamSpec) -> Any:
    """Value of ``spec`` in ``params`` (default if absent), type-checked against the default."""
    v = params.get(spec.name, spec.default)
    d = spec.default
    if isinstance(d, bool):
        if not isinstance(v, bool):
            raise ParamsError(f"parameter '{spec.name}' must be a bool, got {v!r}")
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParamsError(f"parameter '{spec.name}' must be a number, got {v!r}")
        v = type(d)(v) if isinstance(d, float) or float(v).is_integer() else v
        if isinstance(d, int) and not float(v).is_integer():
            raise ParamsError(f"parameter '{spec.name}' must be an integer, got {v!r}")
    elif isinstance(d, (list, tuple)):
        if not isinstance(v, (list, tuple)):
            raise ParamsError(f"parameter '{spec.name}' must be a list, got {v!r}")
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise ParamsError(f"parameter '{spec.name}' must be a list of numbers")
        v = [float(x) for x in v]
        arr = np.asarray(v, float)
        if not np.isfinite(arr).all():
            raise ParamsError(f"parameter '{spec.name}' has non-finite values {v}")
    elif isinstance(d, str) and not isinstance(v, str):
        raise ParamsError(f"parameter '{spec.name}' must be a string, got {v!r}")
    return v


def vector(params: dict[str, Any], spec: ParamSpec, n: int, fill: float | None = None
           ) -> np.ndarray:
    """A per-joint vector parameter of length ``n``; a single value or ``[]`` (-> ``fill``)."""
    v = get(params, spec)
    if len(v) == 0 and fill is not None:
        return np.full(n, fill)
    if len(v) == 1:
        return np.full(n, v[0])
    if len(v) != n:
        raise ParamsError(f"parameter '{spec.name}' needs {n} values (one per joint), got {len(v)}")
    return np.asarray(v, float)


def robot_from_params(params: dict[str, Any]) -> RobotModel:
    """The nominal robot model named by ``robot.description`` / ``robot.limits``."""
    spec = {s.name: s for s in ROBOT_PATH_PARAMS}
    return load_robot(get(params, spec["robot.description"]),
                      get(params, spec["robot.limits"]) or None,
                      joints=parse_joint_list(get(params, spec["robot.joints"])),
                      locked_positions=get(params, spec["robot.locked_positions"]))


def path_from_params(params: dict[str, Any], robot: RobotModel) -> JointPath:
    """The geometric path from ``path.waypoints`` (flat, ``robot.dof`` values per waypoint)."""
    spec = {s.name: s for s in ROBOT_PATH_PARAMS}
    flat = np.asarray(get(params, spec["path.waypoints"]), float)
    n = robot.dof
    if flat.size % n:
        raise ParamsError(f"path.waypoints has {flat.size} values, not a multiple of the "
                          f"{n} joints of '{robot.name}'")
    try:
        return JointPath(flat.reshape(-1, n), robot.joint_names)
    except PathError as e:
        raise ParamsError(f"path.waypoints: {e}") from None


def scenario_name(params: dict[str, Any]) -> str:
    return str(get(params, ROBOT_PATH_PARAMS[0]))


def controller_period(params: dict[str, Any]) -> float:
    """Controller period, s, from ``controller.rate_hz``."""
    rate = float(get(params, {s.name: s for s in ROBOT_PATH_PARAMS}["controller.rate_hz"]))
    if not rate > 0:
        raise ParamsError(f"controller.rate_hz must be > 0, got {rate}")
    return 1.0 / rate
