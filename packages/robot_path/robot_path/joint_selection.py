"""The model's joints out of joint states as a driver publishes them.

A ``joint_state_broadcaster`` publishes its joints in its own order (alphabetical with a URDF),
often with more joints than the model controls (gripper fingers), and the effort in the unit of
the drive (the UR driver: motor current, A). :class:`JointSelection` picks the model's joints by
name, in the model's order, ignores the others, and turns effort into N m with
``robot.effort_scale`` (N m per published unit, per joint; 1 = already N m).
"""

from __future__ import annotations

import numpy as np


class JointSelectionError(ValueError):
    """Joint states that lack a model joint, or a bad effort scale."""


class JointSelection:
    """Selects and orders ``joint_names`` (the model's) from messages' name lists.

    Args:
        joint_names: the model's joints, in its order.
        effort_scale: N m per published effort unit: one value for all joints or one per joint.
    """

    def __init__(self, joint_names: tuple[str, ...], effort_scale=1.0) -> None:
        self.joint_names = tuple(joint_names)
        scale = np.asarray(effort_scale, float).ravel()
        if scale.size == 1:
            scale = np.full(len(self.joint_names), scale[0])
        if scale.shape != (len(self.joint_names),):
            raise JointSelectionError(f"robot.effort_scale needs 1 or {len(self.joint_names)} "
                                      f"values (one per joint), got {scale.size}")
        if not (np.isfinite(scale).all() and (scale != 0).all()):
            raise JointSelectionError(f"robot.effort_scale must be finite and non-zero, got "
                                      f"{scale.tolist()}")
        self.effort_scale = scale
        self.identity = bool((scale == 1.0).all())
        self._cache: dict[tuple[str, ...], np.ndarray] = {}

    def index(self, names) -> np.ndarray:
        """Positions of the model's joints in a message's ``names`` (cached per name list);
        raises JointSelectionError naming the missing joints."""
        key = tuple(names)
        found = self._cache.get(key)
        if found is None:
            where = {n: i for i, n in enumerate(key)}
            missing = [n for n in self.joint_names if n not in where]
            if missing:
                raise JointSelectionError(f"joint states lack the model's joints {missing} "
                                          f"(they name {list(key)})")
            if len(where) != len(key):
                raise JointSelectionError(f"joint states repeat a joint name: {list(key)}")
            found = np.array([where[n] for n in self.joint_names], dtype=np.intp)
            self._cache[key] = found
        return found

    def select(self, names, values) -> np.ndarray:
        """The model's joints' entries of ``values`` (``(..., len(names))``), model order."""
        values = np.asarray(values, float)
        if values.shape[-1] != len(names):
            raise JointSelectionError(f"joint states have {values.shape[-1]} values for "
                                      f"{len(names)} names")
        return values[..., self.index(names)]

    def effort(self, names, values) -> np.ndarray:
        """Effort of the model's joints in N m (published units times ``effort_scale``)."""
        tau = self.select(names, values)
        return tau if self.identity else tau * self.effort_scale

    def to_published(self, tau) -> np.ndarray:
        """N m back into the published unit (what a driver with this scale sends)."""
        tau = np.asarray(tau, float)
        return tau if self.identity else tau / self.effort_scale
