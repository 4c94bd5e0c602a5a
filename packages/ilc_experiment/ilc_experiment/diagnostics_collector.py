"""Assemble per-iteration records from the nodes' ``/diagnostics`` reports.

Each iteration's figures come from three nodes: the planner (``topt_planner: plan``: duration_s,
plan_time_s), the simulator (``robot_sim: run``: tracking errors, torque ratio, saturation) and
the learner (``ilc_learner: correction``: dtau_norm, alpha_norm), each keyed by ``iteration``.
The same collector serves the live runner and the report rebuilt from recorded MCAP files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticStatus
from ilc_ros_common.conversions import diagnostic_level, diagnostic_values

from ilc_experiment.summary import IterationRecord

PLANNER = "topt_planner: plan"
SIM = "robot_sim: run"
LEARNER = "ilc_learner: correction"
_FIELDS = {
    PLANNER: ("duration_s", "plan_time_s"),
    SIM: ("rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
          "saturated_fraction"),
    LEARNER: ("dtau_norm", "alpha_norm"),
}
ERROR = 2


@dataclass
class DiagnosticsCollector:
    """Feed it statuses with :meth:`add`; completed iterations come out of :meth:`pop_completed`."""

    partial: dict[int, dict[str, float]] = field(default_factory=dict)
    sources: dict[int, set[str]] = field(default_factory=dict)
    completed: list[IterationRecord] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: The planner's repeated references: ``{"iteration", "retry", "reason"}`` each.
    retries: list[dict] = field(default_factory=list)
    _emitted: set[int] = field(default_factory=set)

    def add_status(self, status: DiagnosticStatus) -> None:
        """One received ``diagnostic_msgs/DiagnosticStatus``."""
        self.add(status.name, diagnostic_level(status), status.message, diagnostic_values(status))

    def add(self, name: str, level: int, message: str, values: dict[str, str]) -> None:
        """One DiagnosticStatus (``level`` as int: 0 OK, 1 WARN, 2 ERROR)."""
        if name not in _FIELDS:
            return
        if level >= ERROR:
            self.errors.append(f"{name}: {message}")
            return
        if level == 1:
            self.warnings.append(f"{name}: {message}")
            if name == PLANNER and "retry" in values and "iteration" in values:
                self.retries.append({"iteration": int(values["iteration"]),
                                     "retry": int(values["retry"]), "reason": message})
            return
        try:
            it = int(values["iteration"])
            figures = {k: float(values[k]) for k in _FIELDS[name]}
        except (KeyError, ValueError):
            self.warnings.append(f"{name}: report without the expected figures: {message}")
            return
        self.partial.setdefault(it, {}).update(figures)
        self.sources.setdefault(it, set()).add(name)
        if self.sources[it] == set(_FIELDS) and it not in self._emitted:
            self._emitted.add(it)
            self.completed.append(IterationRecord(iteration=it, **self.partial[it]))

    def pop_completed(self) -> list[IterationRecord]:
        out, self.completed = self.completed, []
        return sorted(out, key=lambda r: r.iteration)

    def pop_errors(self) -> list[str]:
        out, self.errors = self.errors, []
        return out
