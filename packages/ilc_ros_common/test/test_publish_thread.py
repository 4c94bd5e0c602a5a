"""The simulator's publish thread: submission order kept across batches and publishers, drain,
a failing publish skipped and kept, close."""

from __future__ import annotations

import threading

import pytest
from ilc_ros_common.publish_thread import PublishThread


def test_batches_go_out_in_submission_order_and_drain_waits_for_them():
    out: list[tuple[str, bytes]] = []
    gate = threading.Event()

    def slow(data: bytes) -> None:  # the first publish holds the thread until released
        gate.wait(5.0)
        out.append(("js", data))

    def clock(data: bytes) -> None:
        out.append(("clock", data))

    pt = PublishThread("test-publish")
    pt.submit([(slow, b"0"), (clock, b"c0")])
    pt.submit([(lambda d: out.append(("js", d)), b"1"), (clock, b"c1")])
    pt.submit([])  # nothing to do: not a batch
    assert pt.pending and not pt.drain(0.05)  # blocked behind the first publish
    gate.set()
    assert pt.drain(5.0) and not pt.pending
    assert out == [("js", b"0"), ("clock", b"c0"), ("js", b"1"), ("clock", b"c1")]
    assert pt.busy_s > 0.0 and pt.error is None
    assert pt.close()


def test_a_failing_publish_is_skipped_and_kept_and_a_closed_thread_takes_nothing():
    out: list[bytes] = []

    def broken(_data: bytes) -> None:
        raise RuntimeError("context is not valid")

    pt = PublishThread()
    pt.submit([(broken, b"x"), (out.append, b"a"), (broken, b"y"), (out.append, b"b")])
    assert pt.drain(5.0)
    assert out == [b"a", b"b"]
    assert isinstance(pt.error, RuntimeError) and "context" in str(pt.error)  # the first one
    pt.submit([(out.append, b"c")])
    assert pt.close() and out == [b"a", b"b", b"c"]  # what was queued still went out
    with pytest.raises(RuntimeError, match="closed"):
        pt.submit([(out.append, b"d")])
