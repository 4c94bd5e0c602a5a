"""Assemble per-iteration records from the nodes' ``/diagnostics`` reports.

Each iteration's figures come from three statuses: the planner's, the simulator's and the
learner's, each keyed by its iteration (names and value keys:
:mod:`ilc_ros_common.diagnostics_contract`); in hybrid mode the learner's status also carries
the identified parameters as ``id.<name>``. Against an external robot the run figures come from
the runner's own status instead of the simulator's (``figures``:
:data:`EXTERNAL_STATUS_FIGURES`, :mod:`ilc_experiment.recorded_figures`). The learner's refusals
of runs (ERROR with an iteration) are kept with their reasons (:attr:`refusals`).
The same collector serves the live runner and the report rebuilt from recorded MCAP files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticStatus
from ilc_ros_common.diagnostics import diagnostic_level, diagnostic_values
from ilc_ros_common.diagnostics_contract import (
    ITERATION_KEY,
    LEARNER_STATUS,
    PLANNER_STATUS,
    RETRY_KEY,
    SIM_STATUS,
    STATUS_FIGURES,
)

from ilc_experiment.recorded_figures import RECORDED_RUN_STATUS
from ilc_experiment.summary import IterationRecord

ERROR = 2

#: The statuses and figures of an iteration against an external robot: the run figures from
#: the runner's recordings (:data:`RECORDED_RUN_STATUS`), not from a simulator.
EXTERNAL_STATUS_FIGURES: dict[str, tuple[str, ...]] = {
    **{k: v for k, v in STATUS_FIGURES.items() if k != SIM_STATUS},
    RECORDED_RUN_STATUS: STATUS_FIGURES[SIM_STATUS],
}


@dataclass(kw_only=True)
class DiagnosticsCollector:
    """Feed it statuses with :meth:`add`; completed iterations come out of :meth:`pop_completed`.
    ``figures``: the statuses an iteration needs and the figures each carries (others are
    ignored)."""

    figures: dict[str, tuple[str, ...]] = field(default_factory=lambda: dict(STATUS_FIGURES))
    partial: dict[int, dict] = field(default_factory=dict)
    sources: dict[int, set[str]] = field(default_factory=dict)
    completed: list[IterationRecord] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: The planner's repeated references: ``{"iteration", "retry", "reason"}`` each.
    retries: list[dict] = field(default_factory=list)
    #: Iterations emitted without all reports (see :meth:`add`), one line each.
    lost: list[str] = field(default_factory=list)
    #: The learner's refusals of runs: ``{"iteration", "reason"}`` each, in arrival order.
    refusals: list[dict] = field(default_factory=list)
    _emitted: set[int] = field(default_factory=set)

    def add_status(self, status: DiagnosticStatus) -> None:
        """One received ``diagnostic_msgs/DiagnosticStatus``."""
        self.add(status.name, diagnostic_level(status), status.message, diagnostic_values(status))

    def add(self, name: str, level: int, message: str, values: dict[str, str]) -> None:
        """One DiagnosticStatus (``level`` as int: 0 OK, 1 WARN, 2 ERROR)."""
        if name not in self.figures:
            return
        if level >= ERROR:
            self.errors.append(f"{name}: {message}")
            if name == LEARNER_STATUS and values.get(ITERATION_KEY, "").isdigit():
                self.refusals.append({"iteration": int(values[ITERATION_KEY]),
                                      "reason": message})
            return
        if level == 1:
            self.warnings.append(f"{name}: {message}")
            if name == PLANNER_STATUS and RETRY_KEY in values and ITERATION_KEY in values:
                self.retries.append({"iteration": int(values[ITERATION_KEY]),
                                     "retry": int(values[RETRY_KEY]), "reason": message})
            return
        try:
            it = int(values[ITERATION_KEY])
            figures = {k: float(values[k]) for k in self.figures[name]}
            if name == LEARNER_STATUS:
                identified = {k[3:]: float(v) for k, v in values.items() if k.startswith("id.")}
                if identified:
                    figures["identified"] = identified
        except (KeyError, ValueError):
            self.warnings.append(f"{name}: report without the expected figures: {message}")
            return
        self.partial.setdefault(it, {}).update(figures)
        self.sources.setdefault(it, set()).add(name)
        if self.sources[it] == set(self.figures) and it not in self._emitted:
            self._emit_lost_before(it)
            self._emitted.add(it)
            self.completed.append(IterationRecord(iteration=it, **self.partial[it]))

    def _emit_lost_before(self, it: int) -> None:
        """Iteration ``it`` is complete: one two or more before it that still misses a report
        will not get it (the loop went on past it, e.g. a node died just after its run; the
        iteration just before may still be on its way): emit it with NaN for the missing
        figures and say which report was lost (:attr:`lost`)."""
        for j in sorted(k for k in self.partial if k < it - 1 and k not in self._emitted):
            missing = sorted(set(self.figures) - self.sources[j])
            figures = {k: float("nan") for name in missing for k in self.figures[name]}
            self._emitted.add(j)
            self.completed.append(IterationRecord(iteration=j, **{**figures, **self.partial[j]}))
            self.lost.append(f"iteration {j}: report lost ({', '.join(missing)}); its figures "
                             "are NaN")

    def pop_completed(self) -> list[IterationRecord]:
        out, self.completed = self.completed, []
        return sorted(out, key=lambda r: r.iteration)

    def pop_errors(self) -> list[str]:
        out, self.errors = self.errors, []
        return out
