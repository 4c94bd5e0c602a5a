"""The optional profile report: where a node's wall time goes, per iteration (no ROS import).

Off unless the process environment has :data:`PROFILE_ENV` = ``1`` (``ilc-experiment`` sets it
for its nodes when the runner profiles the loop, e.g. ``benchmarks/loop.py``); then
:func:`enable_process <ilc_ros_common.speedups.enable_process>` turns it on. Code that wants a
figure wraps the work in ``with PROFILE.timed(key):`` or marks the start of a span across events
with :meth:`Profile.begin` (it ends at the next report); the simulator's publish thread
(:mod:`ilc_ros_common.wire`) adds its writes. The :class:`ilc_ros_common.diagnostics.Reporter`
of a node publishes what was added since its previous report with its next OK report of an
iteration, on :data:`PROFILE_TOPIC` (``diagnostic_msgs/DiagnosticArray``: the report's status
name, ``iteration`` and the figures, s). ``ilc_experiment.loop_profile`` reads them. Off, every
call is a no-op.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import contextmanager

#: Environment variable that turns the profile on in a process (``1``).
PROFILE_ENV = "ILC_PROFILE"
#: Topic of the profile reports (volatile, reliable; not part of the recorded contract).
PROFILE_TOPIC = "ilc/profile"

# Figure keys, s of wall time.
WALL_STEP_KEY = "wall_step_s"  #: simulator: MuJoCo + controller stepping
#: simulator: building the joint states and /clock and handing them to the publish thread, plus
#: the wait for it after the run's last step (the writes overlap the stepping)
WALL_PUBLISH_KEY = "wall_publish_s"
#: simulator: its publish thread's writes of the run's messages (overlapping the stepping)
WALL_PUBLISH_THREAD_KEY = "wall_publish_thread_s"
#: simulator: converting, validating, precomputing the reference (up to the run's start)
WALL_SETUP_KEY = "wall_setup_s"
WALL_RUN_KEY = "wall_run_s"  #: simulator: the whole run, its start to its report
WALL_LEARN_KEY = "wall_learn_s"  #: learner: assembling the run and learning alpha


class Profile:
    """Wall-time figures (s) added up per key until :meth:`take`; no-ops unless enabled."""

    def __init__(self, enabled: bool = False) -> None:
        self.enabled = enabled
        self._figures: dict[str, float] = {}
        self._begun: dict[str, float] = {}  # span key -> its start, perf_counter s

    def add(self, key: str, seconds: float) -> None:
        """Add ``seconds`` to figure ``key``."""
        if self.enabled:
            self._figures[key] = self._figures.get(key, 0.0) + seconds

    @contextmanager
    def timed(self, key: str | None) -> Iterator[None]:
        """Add the wall time of the block to figure ``key`` (None: to none)."""
        if not self.enabled or key is None:
            yield
            return
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(key, time.perf_counter() - t0)

    def begin(self, key: str) -> None:
        """Time figure ``key`` from now to the next :meth:`take` (a span across events, e.g. a
        run up to its report)."""
        if self.enabled:
            self._begun[key] = time.perf_counter()

    def take(self) -> dict[str, float]:
        """The figures added since the last take, the spans begun ending now (cleared)."""
        now = time.perf_counter()
        for key, t0 in self._begun.items():
            self.add(key, now - t0)
        out, self._figures, self._begun = self._figures, {}, {}
        return out


#: This process's profile.
PROFILE = Profile()


def profile_from_env() -> bool:
    """True if this process's environment asks for the profile (:data:`PROFILE_ENV`)."""
    return os.environ.get(PROFILE_ENV, "") == "1"
