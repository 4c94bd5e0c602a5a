"""Start node processes, watch them, and stop them all cleanly (no orphans).

Each child runs in its own process group with stdout/stderr to ``<log_dir>/<name>.log``. Stop
order: SIGINT (the nodes' own handler shuts rclpy down), then SIGTERM, then SIGKILL after
timeouts. :meth:`ProcessGroup.dead` reports a child that exited on its own, with the tail of its
log; :meth:`ProcessGroup.respawn` starts it again with the same command line (its log goes on),
without the arguments given for the first start only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    log_file: object | None = None
    respawns: int = 0


@dataclass
class ProcessGroup:
    """Children started with a common environment ``env`` and logs in ``log_dir``."""

    env: dict[str, str]
    log_dir: Path
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, argv: list[str], first_only: Sequence[str] = ()) -> Child:
        """Start ``argv`` as child ``name``; ``first_only``: arguments appended to this start
        and not to a respawn."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        child = Child(name, argv, self.log_dir / f"{name}.log")
        child.log_file = open(child.log_path, "w")
        self._spawn(child, [*argv, *first_only])
        self.children.append(child)
        return child

    def _spawn(self, child: Child, argv: list[str] | None = None) -> None:
        child.proc = subprocess.Popen(argv or child.argv, env=self.env, stdout=child.log_file,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      start_new_session=True)

    def child(self, name: str) -> Child:
        return next(c for c in self.children if c.name == name)

    def respawn(self, name: str) -> Child:
        """Start the exited child ``name`` again with the same command line and environment."""
        child = self.child(name)
        if child.proc is not None and child.proc.poll() is None:
            raise RuntimeError(f"{name} is still running")
        child.log_file.write(f"--- respawned after exit code {child.proc.returncode} ---\n")
        child.log_file.flush()
        child.respawns += 1
        self._spawn(child)
        return child

    def dead(self) -> list[tuple[str, int, str]]:
        """Children that have exited: ``(name, exit code, last log lines)``."""
        out = []
        for c in self.children:
            if c.proc is not None and c.proc.poll() is not None:
                out.append((c.name, c.proc.returncode, tail(c.log_path)))
        return out

    def peak_rss_mb(self) -> dict[str, float]:
        """Peak resident memory (``VmHWM``, MB) of each child still running."""
        out = {}
        for c in self.children:
            if c.proc is not None and c.proc.poll() is None:
                mb = peak_rss_mb(c.proc.pid)
                if mb is not None:
                    out[c.name] = mb
        return out

    def stop(self, timeout_s: float = 5.0) -> dict[str, int]:
        """Stop every child (SIGINT -> SIGTERM -> SIGKILL); returns their exit codes."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [c for c in self.children if c.proc and c.proc.poll() is None]
            if not alive:
                break
            for c in alive:
                try:
                    os.killpg(c.proc.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + (timeout_s if sig != signal.SIGKILL else 2.0)
            while time.monotonic() < deadline and any(c.proc.poll() is None for c in alive):
                time.sleep(0.05)
        codes = {}
        for c in self.children:
            if c.proc is not None:
                c.proc.wait(timeout=5)
                codes[c.name] = c.proc.returncode
            if c.log_file is not None:
                c.log_file.close()
        return codes


def peak_rss_mb(pid: int) -> float | None:
    """Peak resident memory of process ``pid`` (``VmHWM`` in ``/proc/<pid>/status``), MB;
    None if it cannot be read."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def tail(path: Path, lines: int = 15) -> str:
    """Last ``lines`` lines of a text file ('' if missing)."""
    try:
        return "\n".join(Path(path).read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""
