"""``main()`` helper for the ILC nodes: Jazzy init/spin/shutdown with clean SIGINT/SIGTERM.

rclpy's default signal handling aborted at exit in 3 of 4 runs here (DESIGN.md section 5), so the
nodes install their own handler (``SignalHandlerOptions.NO``) that stops the executor.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from robot_path.input_errors import INPUT_ERRORS, report_input_error


def stop_on_signals() -> threading.Event:
    """Event set on SIGINT/SIGTERM (use with ``rclpy.init(signal_handler_options=NO)``, so the
    node shuts down cleanly in its own ``finally``)."""
    stop = threading.Event()

    def on_signal(signum, frame) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             prog: str | None = None) -> int:
    """Create the node with ``factory`` after ``rclpy.init`` and spin it until a signal.

    Returns the process exit code: 0 on a clean stop, 2 for bad input (parameters, scenario,
    robot or limits files; one line ``<prog>: reason`` on stderr, ``prog`` default the command
    name), 1 if the node failed to start otherwise (``[fatal] Type: reason``).
    """
    name = prog or Path(sys.argv[0]).name
    try:
        rclpy.init(args=args if args is not None else sys.argv,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as e:  # rcl refuses the arguments, e.g. an unparsable --params-file
        return report_input_error(name, e)
    node = None
    executor = SingleThreadedExecutor()
    stop = stop_on_signals()
    code = 0
    try:
        try:
            node = factory()
        except (*INPUT_ERRORS, ParameterException) as e:  # bad input at startup
            code = report_input_error(name, e)
            return code
        executor.add_node(node)
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as e:  # startup failure: say why, exit non-zero
        prefix = f"{prog}:" if prog else f"[fatal] {type(e).__name__}:"
        print(f"{prefix} {e}", file=sys.stderr, flush=True)
        code = 1
    finally:
        executor.shutdown()
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
