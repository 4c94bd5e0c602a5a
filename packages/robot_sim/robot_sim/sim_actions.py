"""What the simulator's protocol (:mod:`robot_sim.sim_protocol`) asks its node to do: plain data.

The node carries the actions of one event out in order: :class:`JointStates`, :class:`Clock` and
:class:`Report` are publications (:mod:`robot_sim.sim_output`), :class:`Persist` a state-file
write, :class:`Log` a log line, :class:`SetTimer` a new period of its stepping timer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from ilc_ros_common.diagnostics_contract import SIM_STATUS


@dataclass(frozen=True, eq=False)
class JointStates:
    """Publish one joint state per row: stamps ``(K,)`` int64 ns, position rad, velocity rad/s
    and effort ``(K, len(names))`` in the columns of ``names``, already as a driver publishes
    them (order, extra joints, effort unit: :mod:`robot_sim.joint_states_layout`)."""

    stamps_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    names: tuple[str, ...] = ()


@dataclass(frozen=True)
class Clock:
    """Publish sim time ``t`` (s) on /clock."""

    t: float


@dataclass(frozen=True)
class Report:
    """Publish a status ``name`` (``robot_sim: run``, or ``robot_sim: approach`` for an
    approach move) at ``level`` ("ok", "warn", "error"), stamped with sim time ``stamp`` (s);
    ``end_of_run``: the report of a run's last sample. A warning or an error is logged as it is
    published."""

    level: str
    message: str
    values: dict[str, Any] = field(default_factory=dict)
    stamp: float = 0.0
    name: str = SIM_STATUS
    end_of_run: bool = False


@dataclass(frozen=True)
class Persist:
    """Keep ``sim_time`` (s) as the time a restarted simulator resumes from."""

    sim_time: float


@dataclass(frozen=True)
class Log:
    """A line for the log (``level``: "info", "warn" or "error")."""

    level: str
    text: str


@dataclass(frozen=True)
class SetTimer:
    """Tick every ``period_s`` s of steady time from now on."""

    period_s: float


Action = JointStates | Clock | Report | Persist | Log | SetTimer
