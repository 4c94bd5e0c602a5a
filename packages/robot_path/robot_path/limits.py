"""Joint limits from a datasheet limits YAML.

Format (one entry per joint, in any order; the description's joint order is used)::

    robot: ur5e
    source: "UR5e datasheet"
    joints:
      shoulder_pan_joint: {effort: 150.0, velocity: 3.14, acceleration: 10.0,
                           lower: -6.28, upper: 6.28, coulomb: 0.0, viscous: 0.0}

Units: effort N m, velocity rad/s, acceleration rad/s^2, lower/upper rad, coulomb N m,
viscous N m s/rad. ``acceleration``, ``lower``/``upper``, ``coulomb`` and ``viscous`` are optional
(no acceleration or position limit, zero friction).

Limits the ROS way (:func:`resolve_limits`): a URDF's ``<limit effort velocity lower upper>``
are the base; a limits file on top overrides per joint, either in the format above or as a
MoveIt ``joint_limits.yaml``::

    joint_limits:
      shoulder_pan_joint: {has_velocity_limits: true, max_velocity: 3.15,
                           has_acceleration_limits: true, max_acceleration: 10.0,
                           has_effort_limits: true, max_effort: 150.0,
                           has_position_limits: true, min_position: -6.28, max_position: 6.28}

A joint left without an effort or velocity limit by all sources is an error naming the joint and
the files.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import yaml


class LimitsError(ValueError):
    """A limits file is missing joints or holds invalid values."""


@dataclass(frozen=True, kw_only=True)
class JointLimits:
    """Per-joint limits, arrays of shape ``(n,)`` in the order of ``names``."""

    names: tuple[str, ...]
    effort: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    coulomb: np.ndarray
    viscous: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        for key in ("effort", "velocity", "acceleration", "lower", "upper", "coulomb", "viscous"):
            arr = np.asarray(getattr(self, key), dtype=float)
            if arr.shape != (n,):
                raise LimitsError(f"limit '{key}' has shape {arr.shape}, expected ({n},)")
            if np.isnan(arr).any():
                raise LimitsError(f"limit '{key}' contains NaN")
            object.__setattr__(self, key, arr)
        for key in ("effort", "velocity", "acceleration"):
            bad = np.flatnonzero(~(getattr(self, key) > 0.0))
            if bad.size:
                j = self.names[bad[0]]
                raise LimitsError(f"{key} limit of joint '{j}' must be > 0, got "
                                  f"{getattr(self, key)[bad[0]]}")
        bad = np.flatnonzero(~(self.lower < self.upper))
        if bad.size:
            j = self.names[bad[0]]
            raise LimitsError(f"position limits of joint '{j}' need lower < upper")
        if (self.coulomb < 0).any() or (self.viscous < 0).any():
            raise LimitsError("friction coefficients must be >= 0")

    def scaled(self, effort: float = 1.0) -> JointLimits:
        """Copy with effort limits multiplied by ``effort``."""
        return replace(self, effort=self.effort * effort)


def limits_from_dict(data: dict, joint_names: tuple[str, ...]) -> JointLimits:
    """Build :class:`JointLimits` from the parsed YAML ``data`` for ``joint_names``."""
    joints = data.get("joints") if isinstance(data, dict) else None
    if not isinstance(joints, dict):
        raise LimitsError("limits file needs a 'joints' mapping")
    missing = [j for j in joint_names if j not in joints]
    if missing:
        raise LimitsError(f"limits file lacks joints {missing}")
    extra = [j for j in joints if j not in joint_names]
    if extra:
        raise LimitsError(f"limits file names joints {extra} that the description does not have")

    def col(key: str, default: float | None) -> np.ndarray:
        vals = []
        for j in joint_names:
            v = joints[j].get(key, default)
            if v is None:
                raise LimitsError(f"joint '{j}' has no '{key}' limit")
            vals.append(float(v))
        return np.array(vals)

    return JointLimits(
        names=tuple(joint_names),
        effort=col("effort", None),
        velocity=col("velocity", None),
        acceleration=col("acceleration", np.inf),
        lower=col("lower", -np.inf),
        upper=col("upper", np.inf),
        coulomb=col("coulomb", 0.0),
        viscous=col("viscous", 0.0),
    )


def load_limits(path: str | Path, joint_names: tuple[str, ...]) -> JointLimits:
    """Read a limits YAML file (format in the module docstring)."""
    with open(path) as f:
        data = yaml.safe_load(f)
    try:
        return limits_from_dict(data, joint_names)
    except LimitsError as e:
        raise LimitsError(f"{path}: {e}") from None


LimitTable = dict[str, dict[str, float]]
_MOVEIT_KEYS = (("velocity", "has_velocity_limits", "max_velocity"),
                ("acceleration", "has_acceleration_limits", "max_acceleration"),
                ("effort", "has_effort_limits", "max_effort"))


def urdf_limit_table(path: str | Path) -> LimitTable:
    """``{joint: {effort, velocity, lower, upper}}`` from the URDF's ``<limit>`` elements (only
    the attributes present; continuous joints have no position limits)."""
    try:
        root = ET.parse(str(path)).getroot()
    except ET.ParseError as e:
        raise LimitsError(f"{path}: not readable XML: {e}") from None
    out: LimitTable = {}
    for joint in root.iter("joint"):
        kind = joint.get("type")
        if kind not in ("revolute", "prismatic", "continuous") or not joint.get("name"):
            continue
        entry: dict[str, float] = {}
        lim = joint.find("limit")
        keys = ("effort", "velocity") if kind == "continuous" else ("effort", "velocity",
                                                                     "lower", "upper")
        for key in keys if lim is not None else ():
            if lim.get(key) is not None:
                try:
                    entry[key] = float(lim.get(key))
                except ValueError:
                    raise LimitsError(f"{path}: joint '{joint.get('name')}' has a non-numeric "
                                      f"limit {key}={lim.get(key)!r}") from None
        out[joint.get("name")] = entry
    return out


def moveit_limit_table(data: dict, source: str) -> LimitTable:
    """Table of a MoveIt ``joint_limits.yaml`` (only the limits whose ``has_*`` flag is true)."""
    joints = data.get("joint_limits")
    if not isinstance(joints, dict):
        raise LimitsError(f"{source}: 'joint_limits' must map joint names to limits")
    out: LimitTable = {}
    for name, e in joints.items():
        if not isinstance(e, dict):
            raise LimitsError(f"{source}: joint_limits.{name} must be a mapping")
        entry: dict[str, float] = {}
        for key, flag, value in _MOVEIT_KEYS:
            if e.get(flag):
                if e.get(value) is None:
                    raise LimitsError(f"{source}: joint '{name}' sets {flag} but no {value}")
                entry[key] = float(e[value])
        if e.get("has_position_limits"):
            for key, value in (("lower", "min_position"), ("upper", "max_position")):
                if e.get(value) is None:
                    raise LimitsError(f"{source}: joint '{name}' sets has_position_limits but "
                                      f"no {value}")
                entry[key] = float(e[value])
        out[str(name)] = entry
    return out


def limit_file_table(path: str | Path) -> tuple[LimitTable, bool]:
    """Table of a limits file in either format, and whether it is MoveIt's."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as e:
        raise LimitsError(f"limits file {path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise LimitsError(f"limits file {path}: not valid YAML ({e})".replace("\n", " ")) from None
    if isinstance(data, dict) and "joint_limits" in data:
        return moveit_limit_table(data, str(path)), True
    joints = data.get("joints") if isinstance(data, dict) else None
    if not isinstance(joints, dict):
        raise LimitsError(f"{path}: limits file needs a 'joints' mapping (project format) or a "
                          "'joint_limits' mapping (MoveIt format)")
    return {str(k): dict(v or {}) for k, v in joints.items()}, False


def resolve_limits(joint_names: tuple[str, ...], all_joints: tuple[str, ...],
                   sources: list[tuple[str, LimitTable]]) -> JointLimits:
    """Limits of ``joint_names`` merged from ``sources`` (later ones override per key).

    ``all_joints`` are every joint of the description (locked ones included): a source may name
    those, not others. Effort and velocity must come from some source for every joint.
    """
    merged: dict[str, dict[str, float]] = {j: {} for j in joint_names}
    for source, table in sources:
        extra = sorted(set(table) - set(all_joints))
        if extra:
            raise LimitsError(f"{source}: names joints {extra} that the description does not "
                              f"have ({list(all_joints)})")
        for j in joint_names:
            merged[j].update(table.get(j, {}))
    where = " or ".join(s for s, _ in sources) or "no limits source"
    for j in joint_names:
        for key in ("effort", "velocity"):
            if merged[j].get(key) is None:
                raise LimitsError(f"joint '{j}' has no {key} limit in {where}")
    try:
        return limits_from_dict({"joints": merged}, tuple(joint_names))
    except LimitsError as e:
        raise LimitsError(f"{where}: {e}") from None
