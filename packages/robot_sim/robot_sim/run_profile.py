"""Where a simulator run's wall time goes, when asked for (``sim.profile``): one more report.

:class:`RunProfile` wraps the protocol (:class:`robot_sim.sim_protocol.SimProtocol`) and the
output (:class:`robot_sim.sim_output.SimOutput`) in timing proxies of the same interface, so the
node and the protocol read the same with and without it. Right after each run's report (done, or
ended by the protective stop) the output then publishes a :data:`PROFILE_STATUS` status of the
same ``run`` and ``iteration`` with these figures, wall time in s:

* :data:`WALL_SETUP_KEY`: validating the reference and preparing the run at its start
  (reference interpolation, feed-forward, noise);
* :data:`WALL_WAIT_KEY`: from accepting the reference to the run's start;
* :data:`WALL_STEP_KEY`: the protocol's work while the run goes: MuJoCo and the controller, the
  samples' sensing and /clock schedule, the run's metrics;
* :data:`WALL_PUBLISH_KEY`: publishing the run's joint states, /clock and report as far as it
  does not overlap the stepping (encoding, handing them to the publish thread, waiting for it
  before the report);
* :data:`WALL_PUBLISH_THREAD_KEY`: the publish thread's writes of the run's messages (they
  overlap the stepping and the wait in :data:`WALL_PUBLISH_KEY`);
* :data:`WALL_RUN_KEY`: from the run's start to its report.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from ilc_ros_common.diagnostics_contract import ITERATION_KEY

from robot_sim.sim_actions import Action, Report

PROFILE_STATUS = "robot_sim: profile"
WALL_SETUP_KEY = "wall_setup_s"
WALL_WAIT_KEY = "wall_wait_s"
WALL_STEP_KEY = "wall_step_s"
WALL_PUBLISH_KEY = "wall_publish_s"
WALL_PUBLISH_THREAD_KEY = "wall_publish_thread_s"
WALL_RUN_KEY = "wall_run_s"


class _Proxy:
    """``inner`` with the methods given replaced."""

    def __init__(self, inner: Any, **methods: Callable) -> None:
        self._inner = inner
        self.__dict__.update(methods)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class RunProfile:
    """Times ``protocol`` (a :class:`~robot_sim.sim_protocol.SimProtocol`) and ``output`` (a
    :class:`~robot_sim.sim_output.SimOutput`, with ``busy_s``) through :attr:`protocol` and
    :attr:`output`, proxies of the same interface; ``now`` is the wall clock, s."""

    def __init__(self, protocol: Any, output: Any, now: Callable[[], float] = time.perf_counter
                 ) -> None:
        self._protocol, self._output, self._now = protocol, output, now
        self._accepted = 0.0  # when the latest reference was accepted
        self._setup = 0.0  # time spent accepting it, s
        self._figures: dict[str, float] | None = None  # of the run in progress
        self._start = 0.0
        self._thread_start = 0.0
        self._counting = False  # the output's time counts for the run (after its start tick)
        self.protocol = _Proxy(protocol, on_reference=self._on_reference, on_tick=self._on_tick)
        self.output = _Proxy(output, publish=self._publish)

    def _on_reference(self, reference: Any, stamp_s: float, iteration: int) -> list[Action]:
        t0 = self._now()
        out = self._protocol.on_reference(reference, stamp_s, iteration)
        if self._figures is not None and not self._protocol.running:
            self._figures = None  # preempted: no profile
        pending = self._protocol.pending
        if pending is not None and pending[0] is reference:
            self._accepted = self._now()
            self._setup = self._accepted - t0
        return out

    def _on_tick(self, wall: float, subscribers: int = 0) -> list[Action]:
        running = self._protocol.running
        t0 = self._now()
        out = self._protocol.on_tick(wall, subscribers)
        t1 = self._now()
        if running and self._figures is not None:
            self._figures[WALL_STEP_KEY] += t1 - t0
            self._counting = True
        elif not running and self._protocol.running:  # started in this tick
            self._start, self._counting = t1, False
            self._figures = {WALL_SETUP_KEY: self._setup + t1 - t0,
                             WALL_WAIT_KEY: t1 - self._accepted, WALL_STEP_KEY: 0.0,
                             WALL_PUBLISH_KEY: 0.0}
        return out

    def _publish(self, actions: Sequence[Action]) -> None:
        t0 = self._now()
        self._output.publish(actions)
        if self._figures is None:
            return
        if not self._counting:  # the start tick's: the idle ticks before the run
            self._thread_start = self._output.busy_s
            return
        self._figures[WALL_PUBLISH_KEY] += self._now() - t0
        end = next((a for a in actions if isinstance(a, Report) and a.end_of_run), None)
        if end is not None:
            self._output.publish([self._report(end)])
        if end is not None or not self._protocol.running:  # reported, or aborted unreported
            self._figures = None

    def _report(self, run_report: Report) -> Report:
        """The profile of the run whose report ``run_report`` was published just now."""
        values = {"run": run_report.values["run"],
                  ITERATION_KEY: run_report.values[ITERATION_KEY], **self._figures,
                  WALL_RUN_KEY: self._now() - self._start,
                  WALL_PUBLISH_THREAD_KEY: self._output.busy_s - self._thread_start}
        return Report("ok", f"run {values['run']} profile", values, run_report.stamp,
                      name=PROFILE_STATUS)
