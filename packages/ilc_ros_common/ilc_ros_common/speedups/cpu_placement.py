"""Where the ROS runner's processes and threads run: CPU priority (nice) and CPU affinity (Linux).

The loop's stages run one after the other (run, learn, plan), but each run has three busy parties
at once: the simulator stepping and writing joint states, and the learner and the recorder
reading them. Left to the scheduler on two cores, the readers land on the simulator's core and
the simulator moves between cores, and its stepping gets markedly slower than offline. With the
simulator alone on one core and everything else on the others it is close to offline
(docs/performance.md); ros2_control's controller manager pins its real-time loop the same way
(its ``cpu_affinity`` parameter). Between runs the simulator only ticks, and the runner's own
threads move to its CPU (:func:`runner_cpus`): the recorder catches up with the run's joint
states there, while the learner learns and the planner plans on the others, undisturbed.
"""


from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class CpuLayout:
    """CPU numbers for the simulator process, and for every other process and thread."""

    simulator: frozenset[int]
    others: frozenset[int]


def cpu_layout(cpus: Iterable[int]) -> CpuLayout | None:
    """The simulator alone on the lowest of ``cpus``, the rest on the others; None with fewer
    than two CPUs (nothing to separate)."""
    ordered = sorted(set(cpus))
    if len(ordered) < 2:
        return None
    return CpuLayout(frozenset(ordered[:1]), frozenset(ordered[1:]))


def node_cpus(layout: CpuLayout, name: str) -> frozenset[int]:
    """CPUs of node process ``name``: the simulator (``robot_sim``) its own, the other nodes
    the other CPUs."""
    return layout.simulator if name == "robot_sim" else layout.others


def runner_cpus(layout: CpuLayout, run_going: bool) -> frozenset[int]:
    """CPUs of the runner's own threads (monitor, recorder): the other nodes' while a run goes,
    the simulator's between runs."""
    return layout.others if run_going else layout.simulator


def lower_thread_priority(nice: int, tids: list[int] | None = None) -> int:
    """Raise the nice value of threads ``tids`` (default: this process's threads but the calling
    one) by ``nice``; Linux keeps a nice value per thread. Returns how many changed (0 where
    threads have no ``/proc/self/task`` entry)."""
    if nice <= 0:
        return 0
    changed = 0
    me = threading.get_native_id()
    for tid in [t for t in thread_ids() if t != me] if tids is None else tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid)
                                                     + nice))
            changed += 1
        except OSError:  # the thread has ended
            pass
    return changed


def thread_ids(pid: int | None = None) -> list[int]:
    """Thread ids of process ``pid`` (default: this one); [] if it has ended."""
    try:
        return [int(t.name) for t in Path(f"/proc/{pid or 'self'}/task").iterdir()]
    except OSError:
        return []


def pin_threads(cpus: Iterable[int], pid: int | None = None) -> int:
    """Run every thread of process ``pid`` (default: this one) on ``cpus`` only; the threads
    they start inherit it. Returns how many changed (ended threads are skipped)."""
    cpus, changed = set(cpus), 0
    for tid in thread_ids(pid):
        try:
            if os.sched_getaffinity(tid) != cpus:
                os.sched_setaffinity(tid, cpus)
                changed += 1
        except OSError:  # the thread has ended
            pass
    return changed


@contextlib.contextmanager
def affinity_restored() -> Iterator[None]:
    """On exit, give every thread of this process that existed on entry (and still runs) its
    CPU affinity back, whatever was pinned meanwhile."""
    previous = {}
    for tid in thread_ids():
        with contextlib.suppress(OSError):
            previous[tid] = os.sched_getaffinity(tid)
    try:
        yield
    finally:
        for tid, cpus in previous.items():
            with contextlib.suppress(OSError):  # the thread has ended
                os.sched_setaffinity(tid, cpus)
