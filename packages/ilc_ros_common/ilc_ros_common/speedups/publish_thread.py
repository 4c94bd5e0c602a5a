"""Publishing on a thread of its own, in submission order (no ROS import: it calls what it is
given).

The unpaced simulator steps MuJoCo and its controller in Python and publishes one joint state per
sample. rclpy's publish of serialized bytes holds the GIL through the DDS write, so the writes do
not run beside the stepping; what a :class:`PublishThread` overlaps is the timer's waits between
the simulator's ticks. Order is kept (one thread, batches in submission order), so joint states
and ``/clock`` go out exactly as if published in line; :meth:`PublishThread.drain` waits until
everything submitted is out (before a run's report, and before anything is published in line
again). With ``max_pending``, :meth:`PublishThread.submit` waits while that many items are
queued, so that a submitter stepping faster than the writes go out does not queue a long run's
messages in memory; waiting costs it nothing, as the writes hold the GIL anyway.
"""


from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Sequence

#: One publication: the publish function (e.g. ``Publisher.publish``) and its argument.
Item = tuple[Callable[[bytes], None], bytes]


class PublishThread:
    """Calls ``publish(data)`` for every submitted ``(publish, data)``, in order, on one daemon
    thread. A publish that raises is skipped (the first error is kept in :attr:`error`).
    ``max_pending`` > 0 bounds the queue (:meth:`submit`)."""

    def __init__(self, name: str = "publisher", max_pending: int = 0) -> None:
        self._cond = threading.Condition()
        self._batches: deque[Sequence[Item]] = deque()
        #: items queued or being published at most before :meth:`submit` waits (0: no bound)
        self.max_pending = int(max_pending)
        self._pending_items = 0
        self._submitted = 0
        self._done = 0
        self._closed = False
        self.error: Exception | None = None
        #: wall time spent in publish calls, s (overlapping the submitter's work)
        self.busy_s = 0.0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, items: Sequence[Item]) -> None:
        """Queue ``items`` for publication after everything submitted before; with
        ``max_pending``, first wait until fewer than that many items are pending (a batch is
        taken whole, and at once when nothing is pending)."""
        if not items:
            return
        with self._cond:
            if self.max_pending > 0:
                self._cond.wait_for(lambda: self._closed or self._pending_items == 0
                                    or self._pending_items + len(items) <= self.max_pending)
            if self._closed:
                raise RuntimeError("the publish thread is closed")
            self._batches.append(items)
            self._pending_items += len(items)
            self._submitted += 1
            self._cond.notify_all()

    @property
    def pending_items(self) -> int:
        """Items submitted and not yet published."""
        with self._cond:
            return self._pending_items

    @property
    def pending(self) -> bool:
        """True while submitted items are not all published."""
        with self._cond:
            return self._done < self._submitted

    def drain(self, timeout_s: float | None = None) -> bool:
        """Wait until everything submitted is published (at most ``timeout_s`` s); True if so."""
        with self._cond:
            return self._cond.wait_for(lambda: self._done >= self._submitted, timeout_s)

    def close(self, timeout_s: float = 5.0) -> bool:
        """Publish what is queued (at most ``timeout_s`` s) and stop the thread; True if all
        went out."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._batches or self._closed)
                if not self._batches:
                    return
                batch = self._batches.popleft()
            t0 = time.perf_counter()
            for publish, data in batch:
                try:
                    publish(data)
                except Exception as e:  # e.g. the context shut down: the rest still goes
                    if self.error is None:
                        self.error = e
            with self._cond:
                self.busy_s += time.perf_counter() - t0
                self._done += 1
                self._pending_items -= len(batch)
                self._cond.notify_all()
