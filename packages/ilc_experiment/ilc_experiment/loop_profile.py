"""Where the wall time of a ROS experiment goes, as the runner sees it (no ROS import).

The runner notes the wall time (monotonic, s) at which each reference and each node's report
arrives, and keeps the figures the nodes give about their own time in their optional profile
report (:mod:`ilc_ros_common.speedups.profile`; ``robot_sim: run``: ``wall_step_s``,
``wall_publish_s``, ``wall_setup_s``, ``wall_run_s``; ``ilc_learner: correction``:
``wall_learn_s``; a figure no node gives makes its part NaN). An iteration i is the wall time
from reference i to reference i+1 at the runner (run, learn, re-plan), split into

* ``stepping_s``: MuJoCo + controller in the simulator;
* ``publishing_s``: building and publishing the joint states and /clock, as far as it does not
  overlap the stepping (the simulator writes them on a thread of its own);
* ``sim_setup_s``: the simulator converting and validating the reference and precomputing the run;
* ``run_waits_s``: the rest of the run (``wall_run_s``, its start to its last sample): unpaced, the
  simulator waiting for the interpreter lock while its publish thread writes (rclpy's publish
  holds it) and for its next timer tick; paced, also the pacing;
* ``learner_s``: assembling the run and learning alpha (after the run's last sample is in);
* ``planner_s``: from the learner's report to reference i+1 at the runner (correction delivery,
  planning, the approach move to the path's start if the arm is elsewhere, building and
  delivering the reference);
* ``waiting_s``: the rest (message delivery, the simulator's idle ticks up to the start, the
  learner taking the last samples, executor overhead, other processes on the cores).

A part whose figure no node gives is NaN and its time counts as waiting. The last iteration has
no next reference and gets no timing. An approach move (``ilc_approach=<k>``, before run k) is no
reference here: the simulator's report and figures that follow it are its own, not a run's, and
its time is the planner's part (the planner sends it before the reference).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import asdict, dataclass, field

from ilc_ros_common.diagnostics_contract import LEARNER_STATUS, SIM_STATUS
from ilc_ros_common.speedups.profile import (
    WALL_LEARN_KEY,
    WALL_PUBLISH_KEY,
    WALL_RUN_KEY,
    WALL_SETUP_KEY,
    WALL_STEP_KEY,
)

SIM = SIM_STATUS
LEARNER = LEARNER_STATUS
PARTS = ("stepping_s", "publishing_s", "sim_setup_s", "run_waits_s", "learner_s", "planner_s",
         "waiting_s")


@dataclass(frozen=True)
class IterationTiming:
    """Wall time of one iteration and its parts, s (see the module docstring)."""

    iteration: int
    wall_s: float
    stepping_s: float
    publishing_s: float
    sim_setup_s: float
    run_waits_s: float
    learner_s: float
    planner_s: float
    waiting_s: float


@dataclass
class LoopProfile:
    """Arrival times (monotonic s) and reported figures, filled by the runner while it runs."""

    started: float
    references: list[float] = field(default_factory=list)
    reports: dict[tuple[str, int], tuple[float, dict[str, str]]] = field(default_factory=dict)
    peak_rss_mb: dict[str, float] = field(default_factory=dict)
    oracle_s: float = 0.0
    #: Arrival of each node's newest OK report, whatever its iteration (monotonic s).
    last_report: dict[str, float] = field(default_factory=dict)
    #: Profile figures of each node's report, by ``(status name, iteration)`` (text values).
    figures: dict[tuple[str, int], dict[str, str]] = field(default_factory=dict)
    #: Arrival of the newest reference or approach move (monotonic s; -inf: none yet).
    last_motion: float = -math.inf
    #: The newest motion is an approach move.
    approaching: bool = False

    def add_reference(self, t: float, approach: bool = False) -> None:
        """Reference number ``len(references)`` arrived at wall time ``t``; ``approach``: an
        approach move did (no reference)."""
        self.last_motion, self.approaching = t, approach
        if not approach:
            self.references.append(t)

    def _approach_of(self, name: str) -> bool:
        return name == SIM and self.approaching

    def add_report(self, name: str, iteration: int, t: float, values: dict[str, str]) -> None:
        """A node's OK report for ``iteration`` arrived at ``t`` (the first one counts; the
        simulator's after an approach move is not a run's)."""
        if not self._approach_of(name):
            self.reports.setdefault((name, iteration), (t, values))
        self.last_report[name] = t

    def add_figures(self, name: str, iteration: int, values: dict[str, str]) -> None:
        """A node's profile figures of ``iteration`` (the first ones count; not an approach
        move's)."""
        if not self._approach_of(name):
            self.figures.setdefault((name, iteration), values)

    @property
    def run_going(self) -> bool:
        """True from a reference's (or an approach move's) arrival until the simulator's next
        run report (its motion)."""
        return self.last_report.get(SIM, -math.inf) < self.last_motion

    @property
    def startup_s(self) -> float:
        """Runner start (processes, discovery, oracle) to the first reference, s (NaN if none)."""
        return self.references[0] - self.started if self.references else math.nan

    def _value(self, name: str, iteration: int, key: str) -> float:
        values = {**self.reports.get((name, iteration), (0.0, {}))[1],
                  **self.figures.get((name, iteration), {})}
        try:
            return float(values[key])
        except (KeyError, ValueError):
            return math.nan

    def iterations(self) -> list[IterationTiming]:
        """Timing of every iteration that has a next reference and all its reports."""
        out = []
        for i in range(len(self.references) - 1):
            learned = self.reports.get((LEARNER, i))
            if learned is None or (SIM, i) not in self.reports:
                continue
            wall = self.references[i + 1] - self.references[i]
            stepping = self._value(SIM, i, WALL_STEP_KEY)
            publishing = self._value(SIM, i, WALL_PUBLISH_KEY)
            parts = {"stepping_s": stepping,
                     "publishing_s": publishing,
                     "sim_setup_s": self._value(SIM, i, WALL_SETUP_KEY),
                     "run_waits_s": self._value(SIM, i, WALL_RUN_KEY) - stepping - publishing,
                     "learner_s": self._value(LEARNER, i, WALL_LEARN_KEY),
                     "planner_s": self.references[i + 1] - learned[0]}
            parts["waiting_s"] = wall - sum(v for v in parts.values() if not math.isnan(v))
            out.append(IterationTiming(iteration=i, wall_s=wall, **parts))
        return out

    def median(self) -> dict[str, float]:
        """Median over :meth:`iterations` of ``wall_s`` and each part, s (NaN if none)."""
        its = self.iterations()
        keys = ("wall_s", *PARTS)
        if not its:
            return {k: math.nan for k in keys}
        return {k: statistics.median(getattr(t, k) for t in its) for k in keys}

    def to_json(self) -> dict:
        return {"startup_s": self.startup_s, "oracle_s": self.oracle_s,
                "peak_rss_mb": dict(self.peak_rss_mb), "median": self.median(),
                "iterations": [asdict(t) for t in self.iterations()]}
