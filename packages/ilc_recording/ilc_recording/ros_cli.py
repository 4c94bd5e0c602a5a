"""Command-line helpers of the node commands (``ilc-record``, ``ilc-replay``); they run through
:func:`ilc_ros_common.node_main.run_node` (init, signals, shutdown)."""

from __future__ import annotations

from collections.abc import Sequence


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(own arguments, [prog, --ros-args ...])`` of a command line ``argv`` (with prog).

    Only what follows ``--ros-args`` goes to rclpy: rcl also takes legacy ``a:=b`` remap rules
    from anywhere on the line, which would swallow a tool's own ``--remap OLD:=NEW``.
    """
    argv = list(argv)
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[1:i], [argv[0], *argv[i:]]
    return argv[1:], [argv[0]]
