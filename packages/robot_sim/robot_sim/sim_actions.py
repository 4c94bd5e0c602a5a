"""What the simulator's protocol (:mod:`robot_sim.sim_protocol`) asks its node to do: plain data.

The node carries the actions of one event out in order: :class:`JointStates`, :class:`Clock` and
:class:`RunReport` are publications (:mod:`robot_sim.sim_output`), :class:`Persist` a
state-file write, :class:`~ilc_ros_common.protocol_actions.Log` a log line, :class:`SetTimer` a
new period of its stepping timer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ilc_ros_common.diagnostics_contract import SIM_STATUS
from ilc_ros_common.protocol_actions import Log, Report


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
class RunReport(Report):
    """A simulator status under ``name`` (``robot_sim: run``, or ``robot_sim: approach`` for an
    approach move), stamped with sim time (s); ``end_of_run``: the report of a run's last
    sample."""

    name: str = SIM_STATUS
    end_of_run: bool = False


@dataclass(frozen=True)
class Persist:
    """Keep ``sim_time`` (s) as the time a restarted simulator resumes from."""

    sim_time: float


@dataclass(frozen=True)
class SetTimer:
    """Tick every ``period_s`` s of steady time from now on."""

    period_s: float


Action = JointStates | Clock | RunReport | Persist | Log | SetTimer

__all__ = ["Action", "Clock", "JointStates", "Log", "Persist", "RunReport", "SetTimer"]
