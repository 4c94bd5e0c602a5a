"""The runner's helper threads yield to the nodes: per-thread nice values (Linux), the calling
(main) thread untouched, ended threads skipped."""

from __future__ import annotations

import os
import sys
import threading

import pytest
from ilc_experiment.ros_experiment import lower_thread_priority

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="per-thread nice values are Linux's")


def test_other_threads_get_lower_priority_and_the_caller_keeps_its_own():
    # in a thread of its own, so that the test process's main thread keeps its priority
    result: dict[str, object] = {}
    started, stop = threading.Event(), threading.Event()

    def helper() -> None:
        result["helper_tid"] = threading.get_native_id()
        started.set()
        stop.wait(10.0)

    def caller() -> None:
        me = threading.get_native_id()
        base = os.getpriority(os.PRIO_PROCESS, me)
        t = threading.Thread(target=helper)
        t.start()
        started.wait(10.0)
        tid = result["helper_tid"]
        before = os.getpriority(os.PRIO_PROCESS, tid)
        result["changed"] = lower_thread_priority(3, [tid, 2 ** 22 + 12345])  # one has ended
        result["helper"] = os.getpriority(os.PRIO_PROCESS, tid) - before
        result["caller"] = os.getpriority(os.PRIO_PROCESS, me) - base
        result["none"] = lower_thread_priority(0)
        stop.set()
        t.join()

    c = threading.Thread(target=caller)
    c.start()
    c.join(20.0)
    assert result["changed"] == 1 and result["helper"] == 3 and result["caller"] == 0
    assert result["none"] == 0
