"""Asking once before a real arm moves (ilc_experiment.motion_consent), on a real pseudo-terminal
and on a process without one."""

from __future__ import annotations

import os
import pty
import subprocess
import sys
import time

import numpy as np
import pytest
from ilc_experiment.motion_consent import (
    ConsentRefusedError,
    MotionPreview,
    ask_once,
    preview_table,
)
from robot_path.robot_model import load_robot

SCRIPT = """
import numpy as np, sys
from ilc_experiment.motion_consent import ConsentRefusedError, MotionPreview, ask_once
from robot_path.robot_model import load_robot
robot = load_robot("planar2")
q = np.linspace([0.0, 0.0], [1.0, -0.5], 11)
preview = MotionPreview(robot.joint_names, q, np.gradient(q, axis=0) * 10, None, 1.0, "approach")
try:
    ask_once(preview, robot.limits, yes=False)
except ConsentRefusedError as e:
    print(f"refused: {e}", file=sys.stderr)
    sys.exit(3)
print("MOVING")
"""


def _preview():
    robot = load_robot("planar2")
    q = np.linspace([0.0, 0.0], [1.0, -0.5], 11)
    return robot, MotionPreview(robot.joint_names, q, np.full_like(q, 0.5), np.ones_like(q),
                                1.0, "approach from the measured position")


def test_the_table_shows_every_joint_its_range_and_speed():
    robot, preview = _preview()
    text = preview_table(preview, robot.limits)
    for name in robot.joint_names:
        assert name in text
    assert "approach from the measured position: 1.00 s" in text and "rad/s" in text


def _on_a_terminal(answer: bytes) -> tuple[int, str]:
    pid, fd = pty.fork()
    if pid == 0:  # the child: stdin, stdout and stderr are the terminal
        os.execv(sys.executable, [sys.executable, "-c", SCRIPT])
    out = b""
    deadline = time.monotonic() + 60
    sent = False
    while time.monotonic() < deadline:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
        if not sent and b"[y/N]" in out:
            os.write(fd, answer)
            sent = True
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), out.decode(errors="replace")


def test_yes_on_a_terminal_moves():
    code, out = _on_a_terminal(b"y\n")
    assert code == 0 and "MOVING" in out and "joint1" in out


def test_anything_else_on_a_terminal_refuses():
    code, out = _on_a_terminal(b"no\n")
    assert code == 3 and "not moving the robot" in out


def test_without_a_terminal_it_refuses_at_once():
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", SCRIPT], stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3 and "no terminal to ask on" in proc.stderr
    assert "MOVING" not in proc.stdout and time.monotonic() - t0 < 30


def test_yes_skips_the_question():
    robot, preview = _preview()
    ask_once(preview, robot.limits, yes=True, read=lambda: pytest.fail("asked"))
    with pytest.raises(ConsentRefusedError):
        ask_once(preview, robot.limits, yes=False, read=lambda: "")
