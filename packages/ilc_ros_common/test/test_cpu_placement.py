"""Where the runner puts processes and threads (Linux): the layout of the CPUs (the runner's own
threads beside the simulator between runs), per-thread affinity of this and other processes
(ended threads skipped), every thread's affinity restored; per-thread nice values for the helper
threads, the calling (main) thread untouched."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
from collections.abc import Iterator

import pytest
from ilc_ros_common.speedups.cpu_placement import (
    CpuLayout,
    affinity_restored,
    cpu_layout,
    lower_thread_priority,
    node_cpus,
    pin_threads,
    runner_cpus,
    thread_ids,
)

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="per-thread CPU affinity and nice values are Linux's")
CPUS = sorted(os.sched_getaffinity(0))
two_cpus = pytest.mark.skipif(len(CPUS) < 2, reason="needs two CPUs")


@contextlib.contextmanager
def helper_thread() -> Iterator[int]:
    """A thread that waits until the block ends; its native id."""
    tid: list[int] = []
    started, stop = threading.Event(), threading.Event()

    def helper() -> None:
        tid.append(threading.get_native_id())
        started.set()
        stop.wait(10.0)

    t = threading.Thread(target=helper)
    t.start()
    started.wait(10.0)
    try:
        yield tid[0]
    finally:
        stop.set()
        t.join()


def test_the_simulator_gets_the_lowest_cpu_alone_and_one_cpu_is_left_alone():
    assert cpu_layout([3, 1, 2]) == CpuLayout(frozenset({1}), frozenset({2, 3}))
    assert cpu_layout([0, 1]) == CpuLayout(frozenset({0}), frozenset({1}))
    assert cpu_layout([5]) is None and cpu_layout([]) is None


def test_the_nodes_keep_their_cpus_and_the_runner_joins_the_simulator_between_runs():
    layout = cpu_layout([0, 1, 2])
    assert node_cpus(layout, "robot_sim") == {0}
    assert node_cpus(layout, "ilc_learner") == node_cpus(layout, "topt_planner") == {1, 2}
    assert runner_cpus(layout, run_going=True) == {1, 2}
    assert runner_cpus(layout, run_going=False) == {0}


@two_cpus
def test_every_thread_of_this_process_is_pinned_and_gets_its_cpus_back():
    me = threading.get_native_id()
    with helper_thread() as helper_tid:
        before = {tid: os.sched_getaffinity(tid) for tid in thread_ids()}
        with affinity_restored():
            changed = pin_threads({CPUS[-1]})
            pinned = {tid: os.sched_getaffinity(tid) for tid in thread_ids()}
            again = pin_threads({CPUS[-1]})  # nothing left to change
        after = {tid: os.sched_getaffinity(tid) for tid in thread_ids()}
    assert {me, helper_tid} <= set(before)
    assert changed == sum(cpus != {CPUS[-1]} for cpus in before.values()) >= 2 and again == 0
    assert pinned == {tid: {CPUS[-1]} for tid in before}
    assert after == before
    assert before[me] == before[helper_tid] == set(CPUS)


@two_cpus
def test_every_thread_of_another_process_is_pinned_and_an_ended_one_is_nothing():
    child = subprocess.Popen([sys.executable, "-c",
                              "import threading, time\n"
                              "for _ in range(3): threading.Thread(target=time.sleep, "
                              "args=(30,), daemon=True).start()\n"
                              "print('ready', flush=True); time.sleep(30)"],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        tids = thread_ids(child.pid)
        assert len(tids) >= 4
        assert pin_threads({CPUS[0]}, child.pid) == len(tids)
        assert {frozenset(os.sched_getaffinity(t)) for t in tids} == {frozenset({CPUS[0]})}
    finally:
        child.kill()
        child.wait()
    assert thread_ids(child.pid) == [] and pin_threads({CPUS[0]}, child.pid) == 0


def test_other_threads_get_lower_priority_and_the_caller_keeps_its_own():
    # in a thread of its own, so that the test process's main thread keeps its priority
    result: dict[str, object] = {}

    def caller() -> None:
        me = threading.get_native_id()
        base = os.getpriority(os.PRIO_PROCESS, me)
        with helper_thread() as tid:
            before = os.getpriority(os.PRIO_PROCESS, tid)
            result["changed"] = lower_thread_priority(3, [tid, 2 ** 22 + 12345])  # one has ended
            result["helper"] = os.getpriority(os.PRIO_PROCESS, tid) - before
            result["caller"] = os.getpriority(os.PRIO_PROCESS, me) - base
            result["none"] = lower_thread_priority(0)

    c = threading.Thread(target=caller)
    c.start()
    c.join(20.0)
    assert result["changed"] == 1 and result["helper"] == 3 and result["caller"] == 0
    assert result["none"] == 0
