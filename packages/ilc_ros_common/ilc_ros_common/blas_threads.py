"""One BLAS thread in each process of the ROS loop (no ROS import).

numpy (and scipy, in the learner and the runner) load an OpenBLAS each, with a thread pool of
one thread per CPU. The loop's linear algebra is small: the learner's normal equations (28 x 28
from about 20,000 rows in the default scenario: 0.79 ms with one thread, 0.93 ms with two), the
correction's banded solves on a 201-point grid. The extra pool threads only wait for work,
spinning, on the CPUs the other nodes need. Measured on this project's 2-CPU machine, default
scenario:

* the learner's pool thread used 82 ms of CPU per iteration (about 0 with one thread);
* with ``OPENBLAS_NUM_THREADS=1`` in the nodes' environment (pools of one thread from the
  start), start-up to the first reference took 2.29 s against 2.59 s (medians of six
  alternating runs of ``benchmarks/loop.py``; the iteration's wall time did not change
  measurably: 0.327 s against 0.335 s). Later, with the start-up lighter, again: 1.58 s
  against 1.73 s (six alternating runs each way).

:func:`limit_blas_threads` sets the sizes at run time, after the imports (every node, however it
is started: that alone did not shorten the start-up, 1.80 s both ways in six alternating runs);
:func:`single_threaded_env` sets them for processes still to start, from their first thread
(``ilc-experiment`` for its nodes).

An environment that sizes the pools itself (``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``,
``MKL_NUM_THREADS``) is left as it is. The limit applies to the libraries loaded when it is set
(the nodes load theirs at import, before their node is built); a BLAS loaded later keeps its
own size.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from contextlib import AbstractContextManager, nullcontext

from threadpoolctl import threadpool_limits

#: Environment variables by which a user sizes the BLAS thread pools (they take precedence).
THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_threads_from_env(env: Mapping[str, str] | None = None) -> str | None:
    """The first of :data:`THREAD_ENV` set (non-empty) in ``env`` (default: this process's
    environment), else None."""
    env = os.environ if env is None else env
    return next((name for name in THREAD_ENV if env.get(name, "").strip()), None)


def single_threaded_env(env: MutableMapping[str, str]) -> None:
    """Make processes started with ``env`` load OpenBLAS with one thread, unless ``env`` sizes
    the pools already (:data:`THREAD_ENV`)."""
    if blas_threads_from_env(env) is None:
        env["OPENBLAS_NUM_THREADS"] = "1"


def limit_blas_threads(threads: int = 1) -> AbstractContextManager[object]:
    """Limit the BLAS thread pools of this process to ``threads`` threads, unless the
    environment sizes them (:data:`THREAD_ENV`).

    Returns a context manager that restores the previous sizes on exit; a caller that keeps the
    limit for the process's life just drops it.
    """
    if threads < 1:
        raise ValueError(f"BLAS threads must be >= 1, got {threads}")
    if blas_threads_from_env() is not None:
        return nullcontext()
    return threadpool_limits(limits=int(threads), user_api="blas")
