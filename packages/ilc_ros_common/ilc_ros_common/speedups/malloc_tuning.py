"""Node processes keep the heap memory they free for the next iteration (glibc; no ROS import).

Each iteration a node does the same work again: the planner builds and solves its problem
(tens of MB of short-lived arrays), the learner filters and solves a run. glibc's malloc gives
freed memory back to the kernel (blocks above its mmap threshold are unmapped when freed, the
free top of a heap above its trim threshold is released), and the next iteration faults every
page of it in again: thousands of minor page faults per plan, and a plan slower than offline.
Both thresholds start at 128 KiB and only grow with the blocks a process frees; the planner
plans on a worker thread of its own, whose heap would keep shrinking.

:func:`keep_freed_memory` raises both thresholds with ``mallopt`` for the process's life. The
price is memory that stays mapped: the freed top of a heap up to :data:`TRIM_THRESHOLD_BYTES`,
and blocks below :data:`MMAP_THRESHOLD_BYTES` that come from a heap, where a gap cannot be
returned. A process's peak (``VmHWM``) does not change: it is reached during the work anyway.
Settings of the user's (:data:`USER_SETTINGS`: ``GLIBC_TUNABLES`` with a ``glibc.malloc.``
tunable, or glibc's ``MALLOC_*_`` variables) are left alone, and so is a C library without
glibc's ``mallopt`` (musl, macOS).
"""


from __future__ import annotations

import ctypes
import os
from collections.abc import Callable, Mapping

#: ``mallopt`` parameters (glibc ``malloc.h``).
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
#: Free memory at the top of a heap kept before it is given back, bytes (glibc: 128 KiB, then
#: twice the largest block freed from an mmap).
TRIM_THRESHOLD_BYTES = 64 * 1024 * 1024
#: Blocks at least this large are mapped on their own (and unmapped when freed), bytes (glibc:
#: 128 KiB, growing to the largest block freed, at most 32 MiB).
MMAP_THRESHOLD_BYTES = 16 * 1024 * 1024
#: Environment variables with which the user tunes glibc's malloc himself.
USER_SETTINGS = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TOP_PAD_",
                 "MALLOC_MMAP_MAX_", "MALLOC_ARENA_MAX")


def malloc_settings_from_env(env: Mapping[str, str] | None = None) -> str | None:
    """The variable of ``env`` (default: this process's environment) that tunes glibc's malloc
    (:data:`USER_SETTINGS`, or ``GLIBC_TUNABLES`` naming a ``glibc.malloc.`` tunable), else None."""
    env = os.environ if env is None else env
    if "glibc.malloc." in env.get("GLIBC_TUNABLES", ""):
        return "GLIBC_TUNABLES"
    return next((name for name in USER_SETTINGS if env.get(name, "").strip()), None)


def glibc_mallopt() -> Callable[[int, int], int] | None:
    """glibc's ``mallopt``, or None where the C library is not glibc."""
    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return None
    # gnu_get_libc_version: glibc only (musl has a mallopt that does nothing).
    if not (hasattr(libc, "gnu_get_libc_version") and hasattr(libc, "mallopt")):
        return None
    mallopt = libc.mallopt
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return mallopt


def keep_freed_memory(trim_threshold: int = TRIM_THRESHOLD_BYTES,
                      mmap_threshold: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Set glibc malloc's trim and mmap thresholds (bytes) for this process, unless the
    environment tunes malloc already (:func:`malloc_settings_from_env`) or the C library is not
    glibc. Returns True if both were set."""
    if trim_threshold < 0 or mmap_threshold < 0:
        raise ValueError(f"malloc thresholds must be >= 0 bytes, got trim {trim_threshold}, "
                         f"mmap {mmap_threshold}")
    if malloc_settings_from_env() is not None:
        return False
    mallopt = glibc_mallopt()
    if mallopt is None:
        return False
    # The mmap threshold first: setting either one ends glibc's growing of both.
    return bool(mallopt(M_MMAP_THRESHOLD, int(mmap_threshold))) and \
        bool(mallopt(M_TRIM_THRESHOLD, int(trim_threshold)))
