"""One BLAS thread in each process of the ROS loop (no ROS import).

numpy (and scipy, in the learner and the runner) load an OpenBLAS each, with a thread pool of
one thread per CPU. The loop's linear algebra is small (the learner's normal equations, the
correction's banded solves on the path grid), and the extra pool threads only wait for work,
spinning, on the CPUs the other nodes need; one thread is as fast for these sizes.

:func:`limit_blas_threads` sets the sizes at run time, after the imports (every node, however it
is started); :func:`single_threaded_env` sets them for processes still to start, from their
first thread (``ilc-experiment`` for its nodes: a shorter start-up).

A pool the environment sizes is left as it is: each BLAS reads its own variables
(:data:`THREAD_ENV_BY_BLAS`: OpenBLAS ``OPENBLAS_NUM_THREADS``, ``GOTO_NUM_THREADS`` or
``OMP_NUM_THREADS``; MKL ``MKL_NUM_THREADS`` or ``OMP_NUM_THREADS``; BLIS ``BLIS_NUM_THREADS``
or ``OMP_NUM_THREADS``), so ``MKL_NUM_THREADS`` alone leaves numpy's OpenBLAS to this module.
The limit applies to the libraries loaded when it is set (the nodes load theirs at import,
before their node is built); a BLAS loaded later keeps its own size.
"""


from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from contextlib import AbstractContextManager, nullcontext

from threadpoolctl import ThreadpoolController

#: Per BLAS (threadpoolctl's ``internal_api``), the environment variables that size its pool
#: when it loads, in its own order of precedence.
THREAD_ENV_BY_BLAS: dict[str, tuple[str, ...]] = {
    "openblas": ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS"),
    "mkl": ("MKL_NUM_THREADS", "OMP_NUM_THREADS"),
    "blis": ("BLIS_NUM_THREADS", "OMP_NUM_THREADS"),
}
#: Every variable of :data:`THREAD_ENV_BY_BLAS`; a BLAS not listed there is sized by any of them.
THREAD_ENV = tuple(dict.fromkeys(v for names in THREAD_ENV_BY_BLAS.values() for v in names))


def blas_threads_from_env(env: Mapping[str, str] | None = None,
                          blas: str | None = None) -> str | None:
    """The first variable set (non-empty) in ``env`` (default: this process's environment)
    that sizes the pool of ``blas`` (a threadpoolctl ``internal_api``; None or one not in
    :data:`THREAD_ENV_BY_BLAS`: any of :data:`THREAD_ENV`), else None."""
    env = os.environ if env is None else env
    names = THREAD_ENV_BY_BLAS.get(blas, THREAD_ENV)
    return next((name for name in names if env.get(name, "").strip()), None)


def single_threaded_env(env: MutableMapping[str, str]) -> None:
    """Make processes started with ``env`` load OpenBLAS (numpy's and scipy's) with one thread,
    unless ``env`` sizes its pool already (:data:`THREAD_ENV_BY_BLAS`)."""
    if blas_threads_from_env(env, "openblas") is None:
        env["OPENBLAS_NUM_THREADS"] = "1"


def limit_blas_threads(threads: int = 1) -> AbstractContextManager[object]:
    """Limit the BLAS thread pools loaded in this process to ``threads`` threads, each unless
    the environment sizes it (:func:`blas_threads_from_env`).

    Returns a context manager that restores the previous sizes on exit; a caller that keeps the
    limit for the process's life just drops it.
    """
    if threads < 1:
        raise ValueError(f"BLAS threads must be >= 1, got {threads}")
    blas = ThreadpoolController().select(user_api="blas")
    free = sorted({lib.internal_api for lib in blas.lib_controllers
                   if blas_threads_from_env(blas=lib.internal_api) is None})
    if not free:
        return nullcontext()
    return blas.select(internal_api=free).limit(limits=int(threads))
