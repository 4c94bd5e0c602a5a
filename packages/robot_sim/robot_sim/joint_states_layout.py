"""How the simulator's joint_states name and order the joints, as a driver publishes them.

A ``joint_state_broadcaster`` publishes its joints in its own order (``sim.joint_states_order``:
``model``, the model's order, or ``alphabetical``, as with a URDF), often with joints the model
does not control (``sim.extra_joints``: published at position 0, velocity 0, effort 0), and the
effort in the drive's unit (published = N m / ``robot.effort_scale``,
:meth:`robot_path.joint_selection.JointSelection.to_published`). :class:`JointStatesLayout`
arranges the model-order arrays of the plant into the published columns.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from robot_path.joint_selection import JointSelection
from robot_path.params import ParamsError

JOINT_STATES_ORDERS = ("model", "alphabetical")


class JointStatesLayout:
    """The published joint_states of the model's ``joint_names``: ``order``
    (:data:`JOINT_STATES_ORDERS`), ``extra_joints`` (names) and ``effort_scale`` (N m per
    published unit, one value or one per joint). Raises ParamsError naming a bad setting."""

    def __init__(self, joint_names: Sequence[str], order: str = "model",
                 extra_joints: Sequence[str] = (), effort_scale=1.0) -> None:
        if order not in JOINT_STATES_ORDERS:
            raise ParamsError(f"sim.joint_states_order must be one of {list(JOINT_STATES_ORDERS)}"
                              f", got '{order}'")
        model = tuple(joint_names)
        extra = tuple(str(e) for e in extra_joints)
        clash = sorted(set(extra) & set(model)) or sorted(
            {e for e in extra if extra.count(e) > 1})
        if clash or any(not e for e in extra):
            raise ParamsError(f"sim.extra_joints must be new, distinct, non-empty joint names, "
                              f"got {list(extra)}")
        try:
            self.selection = JointSelection(model, effort_scale)
        except ValueError as e:
            raise ParamsError(str(e)) from None
        names = model + extra
        self.names: tuple[str, ...] = tuple(sorted(names)) if order == "alphabetical" else names
        self.identity = self.names == model and self.selection.identity
        #: column of each published joint in (model joints..., extra joints...)
        self._columns = np.array([names.index(n) for n in self.names], dtype=np.intp)
        self._extra = len(extra)

    def arrange(self, q: np.ndarray, qd: np.ndarray, effort: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(K, n)`` model-order position rad, velocity rad/s, effort N m as the published
        ``(K, len(names))`` columns (effort in the published unit)."""
        if self.identity:
            return q, qd, effort
        effort = self.selection.to_published(effort)
        if self._extra:
            pad = np.zeros((np.shape(q)[0], self._extra))
            q, qd, effort = (np.concatenate([np.asarray(a, float), pad], axis=1)
                             for a in (q, qd, effort))
        c = self._columns
        return np.asarray(q)[:, c], np.asarray(qd)[:, c], np.asarray(effort)[:, c]
