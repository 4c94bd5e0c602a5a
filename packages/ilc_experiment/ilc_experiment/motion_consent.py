"""Asking once before a real arm moves.

In external-robot mode the runner commands a robot it does not simulate. Before the first
motion it shows what will move and how fast (per joint: the range of the path and the approach
from the measured position, the peak velocity and torque against the limits) and asks once.
``--yes`` answers for the user; with no terminal on standard input and no ``--yes`` it refuses
to start rather than wait for an answer nobody can give.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

import numpy as np
from robot_path.limits import JointLimits


class ConsentRefusedError(RuntimeError):
    """The user said no, or nobody can be asked (no terminal and no ``--yes``)."""


@dataclass(frozen=True)
class MotionPreview:
    """What the first motion does: positions ``(K, n)`` rad, velocities rad/s and the
    feed-forward or model torque N m over it (``None`` when unknown)."""

    joint_names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    torques: np.ndarray | None
    duration_s: float
    what: str


def preview_table(preview: MotionPreview, limits: JointLimits) -> str:
    """A table of the motion per joint: from, to, range, peak velocity and torque ratios."""
    q, qd = preview.positions, preview.velocities
    rows = [f"{preview.what}: {preview.duration_s:.2f} s",
            f"{'joint':<24} {'from':>8} {'min':>8} {'max':>8} {'|qd| max':>9} {'of lim':>7}"
            f" {'|tau|/lim':>9}"]
    for j, name in enumerate(preview.joint_names):
        vel = float(np.max(np.abs(qd[:, j])))
        tau = "" if preview.torques is None else \
            f"{np.max(np.abs(preview.torques[:, j])) / limits.effort[j]:9.2f}"
        rows.append(f"{name:<24} {q[0, j]:8.3f} {q[:, j].min():8.3f} {q[:, j].max():8.3f} "
                    f"{vel:9.3f} {vel / limits.velocity[j]:7.0%} {tau}")
    rows.append("positions in rad, velocities in rad/s")
    return "\n".join(rows)


def ask_once(preview: MotionPreview, limits: JointLimits, *, yes: bool,
             stdin: TextIO | None = None, stdout: TextIO | None = None,
             read: Callable[[], str] | None = None) -> None:
    """Show ``preview`` and ask "move the robot?"; raise ConsentRefusedError unless the answer is
    yes (or ``yes``). Without a terminal on ``stdin`` and without ``yes``, refuse at once."""
    stdin = sys.stdin if stdin is None else stdin
    stdout = sys.stdout if stdout is None else stdout
    print(preview_table(preview, limits), file=stdout, flush=True)
    if yes:
        print("--yes given: moving the robot", file=stdout, flush=True)
        return
    if read is None:
        if stdin is None or not stdin.isatty():
            raise ConsentRefusedError("the robot would move, but there is no terminal to ask on: "
                                 "run in a terminal, or pass --yes")
        read = stdin.readline
    print("Move the robot? [y/N] ", end="", file=stdout, flush=True)
    answer = read().strip().lower()
    if answer not in ("y", "yes"):
        raise ConsentRefusedError(f"not moving the robot (answer {answer!r})")
