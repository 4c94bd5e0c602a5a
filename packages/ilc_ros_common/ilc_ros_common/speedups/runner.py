"""The ROS runner's speed machinery (Linux for the placement; no ROS import)."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Mapping, MutableMapping
from contextlib import ExitStack

from ilc_ros_common.speedups import cpu_placement as placement
from ilc_ros_common.speedups.blas_threads import limit_blas_threads, single_threaded_env
from ilc_ros_common.speedups.profile import PROFILE_ENV
from ilc_ros_common.speedups.shm_segments import participant_segments, remove_dead_segments

#: The node that gets a lower CPU priority when the processes are left to the scheduler.
LEARNER = "ilc_learner"
#: ``nice`` of the learner when the processes are not placed: its intake of joint states is not
#: urgent while a run goes (it learns after the run's end), and unplaced it takes CPU from the
#: simulator's stepping.
UNPLACED_LEARNER_NICE = 10


class RunnerSpeedups:
    """Speed settings of one ROS experiment; use as a context manager around it.

    On construction ``env`` (the node processes' environment) gets BLAS pools of one thread
    and ``MUJOCO_GL=disable`` (no node renders: ``import mujoco`` then skips glfw), and
    :data:`~.profile.PROFILE_ENV` with ``profile``. Inside the block this process's BLAS runs on
    one thread, and on exit its threads get their CPU affinity back and the Fast DDS segments
    that processes killed meanwhile left in ``/dev/shm`` are removed (said through ``echo``).

    With ``pin_cpus`` and two CPUs or more, :meth:`place` puts the simulator alone on the first
    CPU while a run goes, the other nodes and this process on the rest (this process on the
    simulator's CPU between runs). :meth:`nice` is each node's CPU priority (``learner_nice``;
    None: 10 when the processes are not placed, else 0); :meth:`lower_helpers` and
    :meth:`lower_this_thread` lower this process's helper threads by ``helper_nice``.
    """

    def __init__(self, env: MutableMapping[str, str], *, pin_cpus: bool = True,
                 learner_nice: int | None = None, helper_nice: int = 10,
                 profile: bool = False, echo: Callable[[str], object] = print) -> None:
        single_threaded_env(env)
        env["MUJOCO_GL"] = "disable"
        if profile:
            env[PROFILE_ENV] = "1"
        self.layout = placement.cpu_layout(os.sched_getaffinity(0)) if pin_cpus else None
        if learner_nice is None:
            learner_nice = UNPLACED_LEARNER_NICE if self.layout is None else 0
        self.learner_nice = learner_nice
        self.helper_nice = helper_nice
        self.echo = echo
        self._placed: tuple[int, bool] | None = None
        self._segments_before: set[str] = set()
        self._stack = ExitStack()

    def __enter__(self) -> RunnerSpeedups:
        self._segments_before = participant_segments()
        self._stack.enter_context(placement.affinity_restored())
        self._stack.enter_context(limit_blas_threads())
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()
        removed, freed = remove_dead_segments(names=participant_segments()
                                              - self._segments_before)
        if removed:
            self.echo(f"removed {len(removed)} shared-memory segment(s) of killed processes "
                      f"({freed / 2 ** 20:.0f} MiB in /dev/shm)")

    def nice(self, node: str) -> int:
        """CPU priority (``nice`` increment) to start node process ``node`` with."""
        return self.learner_nice if node == LEARNER else 0

    def lower_helpers(self) -> None:
        """This process's threads but the calling one yield to the nodes (recorder, DDS)."""
        placement.lower_thread_priority(self.helper_nice)

    def lower_this_thread(self) -> None:
        """The calling thread yields to the nodes (e.g. the oracle's)."""
        placement.lower_thread_priority(self.helper_nice, [threading.get_native_id()])

    def place(self, pids: Mapping[str, int], references: int, run_going: bool) -> None:
        """Place the node processes (``pids`` by name) and this process's threads, from the
        first reference on (before it, the start-up uses every CPU), again for every reference
        (a respawned node, threads started meanwhile) and at every run's start and end."""
        if self.layout is None or references == 0 or self._placed == (references, run_going):
            return
        self._placed = (references, run_going)
        for name, pid in pids.items():
            placement.pin_threads(placement.node_cpus(self.layout, name), pid)
        placement.pin_threads(placement.runner_cpus(self.layout, run_going))
