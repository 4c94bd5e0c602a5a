"""The simulator's publish thread: submission order kept across batches and publishers, drain,
a failing publish skipped and kept, close."""

from __future__ import annotations

import threading

import pytest
from ilc_ros_common.speedups.publish_thread import PublishThread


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


def test_max_pending_makes_submit_wait_until_the_writes_catch_up_in_order():
    out: list[bytes] = []
    gate = threading.Event()

    def slow(data: bytes) -> None:
        gate.wait(5.0)
        out.append(data)

    pt = PublishThread("test-bounded", max_pending=3)
    pt.submit([(slow, b"0"), (slow, b"1")])
    pt.submit([(slow, b"2")])  # 3 pending: at the bound, taken
    third = threading.Thread(target=pt.submit, args=([(slow, b"3")],))
    third.start()
    third.join(0.2)
    assert third.is_alive() and pt.pending_items == 3  # waits for the writes
    gate.set()
    third.join(5.0)
    assert not third.is_alive()
    big = [(out.append, bytes([65 + k])) for k in range(5)]  # larger than the bound
    pt.submit(big)  # taken once nothing is pending
    assert pt.drain(5.0) and pt.pending_items == 0
    assert out == [b"0", b"1", b"2", b"3", b"A", b"B", b"C", b"D", b"E"]
    assert pt.close()


def test_a_submit_waiting_on_the_bound_is_released_by_close():
    gate = threading.Event()
    pt = PublishThread("test-bounded-close", max_pending=1)
    pt.submit([(lambda _d: gate.wait(5.0), b"0")])
    errors: list[Exception] = []

    def submit() -> None:
        try:
            pt.submit([(lambda _d: None, b"1")])
        except RuntimeError as e:
            errors.append(e)

    waiting = threading.Thread(target=submit)
    waiting.start()
    waiting.join(0.1)
    assert waiting.is_alive()
    closer = threading.Thread(target=pt.close)
    closer.start()
    waiting.join(5.0)
    assert not waiting.is_alive() and "closed" in str(errors[0])
    gate.set()
    closer.join(5.0)
