"""shm_segments: a segment is dead when nobody holds the flock on its lock file (files in a
temporary directory, locks taken by this process on open file descriptions of their own)."""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

from ilc_ros_common.speedups.shm_segments import (
    dead_segments,
    mapped_segments,
    participant_segments,
    remove_dead_segments,
)


def segment(directory: Path, name: str, size: int = 4096, age_s: float = 60.0) -> Path:
    """A fake segment ``name`` of ``size`` bytes and its lock file, ``age_s`` old."""
    (directory / name).write_bytes(b"\0" * size)
    lock = directory / f"{name}_el"
    lock.write_bytes(b"")
    t = time.time() - age_s
    os.utime(lock, (t, t))
    return lock


def test_only_unlocked_old_participant_segments_are_dead(tmp_path):
    segment(tmp_path, "fastrtps_dead", size=8192)
    held = os.open(segment(tmp_path, "fastrtps_alive"), os.O_RDWR)
    fcntl.flock(held, fcntl.LOCK_EX)  # what a live participant holds
    segment(tmp_path, "fastrtps_young", age_s=0.0)  # its creator may be about to lock it
    segment(tmp_path, "fastrtps_port7000")  # ports are shared and reused: left alone
    (tmp_path / "fastrtps_nolock").write_bytes(b"")  # no lock file: not judged
    (tmp_path / "other").write_bytes(b"")
    try:
        assert participant_segments(tmp_path) == {"fastrtps_dead", "fastrtps_alive",
                                                  "fastrtps_young", "fastrtps_nolock"}
        assert dead_segments(tmp_path) == ["fastrtps_dead"]
        assert dead_segments(tmp_path, names=["fastrtps_alive"]) == []
        assert remove_dead_segments(tmp_path) == (["fastrtps_dead"], 8192)
        assert not (tmp_path / "fastrtps_dead").exists()
        assert not (tmp_path / "fastrtps_dead_el").exists()
        assert (tmp_path / "fastrtps_alive").exists() and (tmp_path / "fastrtps_young").exists()
        assert (tmp_path / "fastrtps_port7000").exists()
    finally:
        os.close(held)
    assert dead_segments(tmp_path) == ["fastrtps_alive"]  # its owner is gone now
    assert dead_segments(tmp_path, min_age_s=0.0) == ["fastrtps_alive", "fastrtps_young"]


def test_a_missing_directory_has_no_segments(tmp_path):
    assert participant_segments(tmp_path / "none") == set()
    assert remove_dead_segments(tmp_path / "none") == ([], 0)


def test_an_ended_process_maps_no_segment(tmp_path):
    assert mapped_segments(2 ** 22 + 1, tmp_path) == set()  # above pid_max: no such process
