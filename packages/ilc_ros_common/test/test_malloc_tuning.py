"""keep_freed_memory: glibc's own accounting (mallinfo2) shows where a freed block goes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
from ilc_ros_common.speedups.malloc_tuning import (
    MMAP_THRESHOLD_BYTES,
    TRIM_THRESHOLD_BYTES,
    glibc_mallopt,
    keep_freed_memory,
    malloc_settings_from_env,
)

#: In a fresh interpreter: optionally keep_freed_memory(), then malloc and free a 12 MiB block
#: (between glibc's default 128 KiB mmap threshold and MMAP_THRESHOLD_BYTES) and report
#: glibc's figures (mallinfo2, bytes) while it is held and after it is freed.
PROBE = textwrap.dedent("""
    import ctypes, json, sys
    from ilc_ros_common.speedups.malloc_tuning import keep_freed_memory
    applied = keep_freed_memory() if sys.argv[1] == "on" else None
    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]
    libc = ctypes.CDLL(None)
    libc.mallinfo2.restype = MallInfo2
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = (ctypes.c_void_p,)
    size = 12 * 1024 * 1024
    before = libc.mallinfo2()
    block = libc.malloc(size)
    ctypes.memset(block, 1, size)
    held = libc.mallinfo2()
    libc.free(block)
    freed = libc.mallinfo2()
    print(json.dumps({"applied": applied, "size": size,
                      "mapped_while_held": held.hblkhd - before.hblkhd,
                      "heap_growth_while_held": held.arena - before.arena,
                      "keepcost_after_free": freed.keepcost}))
""")


def _probe(mode: str, **env: str) -> dict:
    clean = {k: v for k, v in os.environ.items()
             if k != "GLIBC_TUNABLES" and not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", PROBE, mode], env={**clean, **env},
                         capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)


needs_glibc = pytest.mark.skipif(glibc_mallopt() is None, reason="glibc's malloc only")


@needs_glibc
def test_by_default_a_freed_large_block_goes_back_to_the_kernel():
    r = _probe("off")
    assert r["mapped_while_held"] >= r["size"]  # an mmap of its own ...
    assert r["keepcost_after_free"] < r["size"]  # ... unmapped when freed


@needs_glibc
def test_kept_a_freed_block_stays_in_the_heap_for_the_next_use():
    r = _probe("on")
    assert r["applied"] is True
    assert r["mapped_while_held"] == 0
    assert r["heap_growth_while_held"] >= r["size"]
    assert r["keepcost_after_free"] >= r["size"]  # the heap's top, not trimmed


@needs_glibc
def test_the_users_malloc_tuning_is_left_alone():
    r = _probe("on", GLIBC_TUNABLES="glibc.malloc.check=0")
    assert r["applied"] is False
    assert r["mapped_while_held"] >= r["size"]


def test_user_settings_are_recognised():
    assert malloc_settings_from_env({}) is None
    assert malloc_settings_from_env({"GLIBC_TUNABLES": "glibc.rtld.nns=2"}) is None
    assert malloc_settings_from_env(
        {"GLIBC_TUNABLES": "glibc.rtld.nns=2:glibc.malloc.trim_threshold=1"}) == "GLIBC_TUNABLES"
    assert malloc_settings_from_env({"MALLOC_ARENA_MAX": "2"}) == "MALLOC_ARENA_MAX"
    assert malloc_settings_from_env({"MALLOC_TRIM_THRESHOLD_": " "}) is None


def test_thresholds_are_checked():
    with pytest.raises(ValueError, match="trim -1"):
        keep_freed_memory(trim_threshold=-1)
    assert MMAP_THRESHOLD_BYTES < TRIM_THRESHOLD_BYTES
