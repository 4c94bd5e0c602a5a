"""One executed run as the robot reports it: what the learner learns from.

Samples are at the controller period; ``t`` is time since the start of the reference (s).
``q_m``/``qd_m`` are measured joint positions (rad) and velocities (rad/s), ``tau_m`` the torque
actually applied (after saturation, plus sensor noise), N m. ``tau_cmd`` is the commanded torque
before saturation and ``saturated`` flags samples where any joint saturated; both are known only
to the simulator (a real robot may not report them) and are None when unknown.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass

import numpy as np


@dataclass(frozen=True)
class MeasuredRun:
    """Measured run; arrays ``(K, n)`` except ``t`` and ``saturated`` (``(K,)``)."""

    joint_names: tuple[str, ...]
    t: np.ndarray
    q_m: np.ndarray
    qd_m: np.ndarray
    tau_m: np.ndarray
    _: KW_ONLY
    tau_cmd: np.ndarray | None = None
    saturated: np.ndarray | None = None
    q_ref: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0
