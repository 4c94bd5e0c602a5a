"""process_group: arguments for the first start only are not repeated on a respawn."""

from __future__ import annotations

import sys
import time

from ilc_experiment.process_group import ProcessGroup


def _wait_exit(group: ProcessGroup, name: str) -> None:
    end = time.monotonic() + 20
    while group.child(name).proc.poll() is None:
        assert time.monotonic() < end, "child did not exit"
        time.sleep(0.02)


def test_first_only_arguments_not_on_respawn(tmp_path):
    group = ProcessGroup({}, tmp_path)
    argv = [sys.executable, "-c", "import sys; print('argv', sys.argv[1:], flush=True)", "base"]
    try:
        group.start("echo", argv, first_only=["--first"])
        _wait_exit(group, "echo")
        group.respawn("echo")
        _wait_exit(group, "echo")
    finally:
        group.stop()
    lines = [ln for ln in (tmp_path / "echo.log").read_text().splitlines()
             if ln.startswith("argv")]
    assert lines == ["argv ['base', '--first']", "argv ['base']"], lines
    assert group.child("echo").argv == argv
