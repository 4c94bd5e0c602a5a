"""Fast DDS shared-memory segments that dead processes left behind (Linux; no ROS import).

With the discovery range ``LOCALHOST`` every participant maps a segment of its own,
``/dev/shm/fastrtps_<guid>`` (4 MiB with the runner's profile, ``dds_discovery.py``), beside a
lock file ``<segment>_el`` on which it holds an ``flock`` while it lives. A participant that
exits removes both; one killed (SIGKILL, the OOM killer, a crash) leaves them, and ``/dev/shm``
is memory: an experiment whose nodes are killed and respawned kept 4 MiB more per kill. This is
the check Fast DDS's own ``fastdds shm clean`` makes: a segment whose lock nobody holds belongs to
a dead process. Port segments (``fastrtps_port<n>``) are shared by the participants that send to
a port and are reused by number (Fast DDS resets a dead port when it opens it): they are left.

A segment is taken as dead only if its lock file is at least ``min_age_s`` old, so that a
participant between creating its lock file and locking it is not mistaken for a dead one.
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterable
from pathlib import Path

SHM_DIR = Path("/dev/shm")
PREFIX = "fastrtps_"
LOCK_SUFFIX = "_el"
PORT_PREFIX = "fastrtps_port"
#: Lock files younger than this (s) are never taken for a dead participant's.
MIN_AGE_S = 1.0


def participant_segments(directory: Path = SHM_DIR) -> set[str]:
    """Names of the per-participant segments in ``directory`` (no lock files, no ports)."""
    try:
        names = [p.name for p in directory.iterdir()]
    except OSError:
        return set()
    return {n for n in names if n.startswith(PREFIX) and not n.endswith(LOCK_SUFFIX)
            and not n.startswith(PORT_PREFIX)}


def mapped_segments(pid: int | str, directory: Path = SHM_DIR) -> set[str]:
    """Names of the participant segments of ``directory`` that process ``pid`` maps: its own
    and those of the participants it reads from (empty once it has ended)."""
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return set()
    prefix = f"{directory}/{PREFIX}"
    mapped = {Path(line.split()[-1]).name for line in maps.splitlines() if prefix in line}
    return mapped & participant_segments(directory)


def _owner_alive(lock: Path) -> bool:
    """True if a process holds the ``flock`` on ``lock`` (or it cannot be opened)."""
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True  # held: its participant lives
    finally:
        os.close(fd)  # releases the lock just taken
    return False


def dead_segments(directory: Path = SHM_DIR, names: Iterable[str] | None = None,
                  min_age_s: float = MIN_AGE_S) -> list[str]:
    """Participant segments of ``directory`` (only those in ``names``, if given) whose lock
    file exists, is at least ``min_age_s`` old and is held by no process, sorted."""
    now = time.time()
    candidates = participant_segments(directory)
    if names is not None:
        candidates &= set(names)
    dead = []
    for name in sorted(candidates):
        lock = directory / f"{name}{LOCK_SUFFIX}"
        try:
            age = now - lock.stat().st_mtime
        except OSError:
            continue  # no lock file: not a segment this module knows how to judge
        if age >= min_age_s and not _owner_alive(lock):
            dead.append(name)
    return dead


def remove_dead_segments(directory: Path = SHM_DIR, names: Iterable[str] | None = None,
                         min_age_s: float = MIN_AGE_S) -> tuple[list[str], int]:
    """Remove the :func:`dead_segments` and their lock files; returns their names and their
    total size, bytes (files that vanished meanwhile are skipped)."""
    removed, freed = [], 0
    for name in dead_segments(directory, names, min_age_s):
        segment = directory / name
        try:
            size = segment.stat().st_size
            segment.unlink()
        except OSError:
            continue
        (directory / f"{name}{LOCK_SUFFIX}").unlink(missing_ok=True)
        removed.append(name)
        freed += size
    return removed, freed
