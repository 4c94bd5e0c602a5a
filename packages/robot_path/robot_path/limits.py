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
"""

from __future__ import annotations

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
