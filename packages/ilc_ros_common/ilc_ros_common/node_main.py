"""How every ILC process runs ROS: init, spin, clean SIGINT/SIGTERM, shutdown, in one place.

rclpy's default signal handling can abort at exit, so the processes install their own handler
(``SignalHandlerOptions.NO``): a signal only sets a flag, the spin loop sees it and the process
shuts down in its own ``finally`` (executor, nodes, context, in that order), restoring the
previous handlers.

* :func:`run_node`: a node process (simulator, learner, planner, ``ilc-record``,
  ``ilc-replay``): switch the speed machinery on (:func:`ilc_ros_common.speedups.enable_process`),
  create the node, spin until a signal (or until its ``body`` returns).
* :class:`RosSession`: the same init/signal/shutdown path for a process that spins several
  nodes in its own loop (the ROS runner of ``ilc-experiment``).

The executor is rclpy's SingleThreadedExecutor, or with ``events_executor`` its EventsExecutor
(C++: no Python wait set rebuilt per wake-up: cheaper for a node woken often, the learner by
every batch of joint states, the simulator by every tick), spun in ``spin_once`` steps
(``EventsExecutor.spin()`` itself keeps a CPU busy and runs no timer callback in rclpy 7.1).
A node that wakes its executor with a guard condition (the planner's worker) cannot use it: the
EventsExecutor has no guard conditions.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import FrameType

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from robot_path.input_errors import INPUT_ERRORS, report_input_error

from ilc_ros_common import speedups

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SPIN_PERIOD_S = 0.05


class RosSession:
    """rclpy initialized on ``context`` (default: rclpy's default context; ``domain_id``: the
    DDS domain, default ROS_DOMAIN_ID), one executor (a SingleThreadedExecutor, or with
    ``events_executor`` rclpy's EventsExecutor where rclpy has one), SIGINT/SIGTERM caught into
    :attr:`signal`. Use as a context manager; on exit the executor is shut down, the added
    nodes are destroyed (newest first) and the context is shut down."""

    def __init__(self, args: Sequence[str] | None = None, *, domain_id: int | None = None,
                 context: Context | None = None, events_executor: bool = False) -> None:
        self.signal: int | None = None
        self.nodes: list[Node] = []
        self._old_handlers: dict[int, object] = {}
        rclpy.init(args=list(args) if args is not None else sys.argv, context=context,
                   domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.context = context if context is not None else rclpy.get_default_context()
        self.executor = _executor(self.context, events_executor)
        for s in STOP_SIGNALS:
            self._old_handlers[s] = signal.signal(s, self._on_signal)

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.signal = signum

    @property
    def stopped(self) -> bool:
        """True once a stop signal arrived or the context was shut down."""
        return self.signal is not None or not self.context.ok()

    def add(self, node: Node) -> Node:
        """Spin ``node`` from now on (destroyed when the session closes)."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_once(self, timeout_s: float = SPIN_PERIOD_S) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, done: Callable[[], object], timeout_s: float | None = None) -> bool:
        """Spin until ``done()`` is truthy (True), or False on a signal, a shut-down context or
        after ``timeout_s`` s (None: no limit)."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while not done():
            if self.stopped or (end is not None and time.monotonic() >= end):
                return False
            self.spin_once()
        return True

    def spin_for(self, seconds: float) -> bool:
        """Spin ``seconds`` s; False if stopped earlier."""
        self.spin_until(lambda: False, seconds)
        return not self.stopped

    def close(self) -> None:
        self.executor.shutdown()
        for node in reversed(self.nodes):
            node.destroy_node()
        self.nodes.clear()
        rclpy.try_shutdown(context=self.context)
        for s, h in self._old_handlers.items():
            signal.signal(s, h)
        self._old_handlers.clear()

    def __enter__(self) -> RosSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _executor(context: Context, events: bool) -> Executor:
    """rclpy's EventsExecutor on ``context`` if ``events`` and rclpy has one, else a
    SingleThreadedExecutor."""
    if events:
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy without it: the Python executor does the same job
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             prog: str | None = None, *,
             body: Callable[[Node, RosSession], int] | None = None,
             events_executor: bool = False) -> int:
    """Create the node with ``factory`` after ``rclpy.init`` and spin it until a signal, or run
    ``body(node, session)`` (it spins through the session) and return its exit code.
    ``events_executor``: spin it with rclpy's EventsExecutor (module docstring).

    Returns the process exit code: 0 on a clean stop, the body's code, 2 for bad input (rcl
    refusing the arguments, or parameters, scenario, robot or limits files: one line
    ``<prog>: reason`` on stderr, ``prog`` default the command name), 1 if the node failed to
    start otherwise (one line ``<prog>:`` or ``[fatal] <exception type>:`` and the reason).
    """
    name = prog or Path(sys.argv[0]).name
    with speedups.enable_process():  # before the node builds its models and publishers
        return _run_session(name, factory, args, prog, body, events_executor)


def _run_session(name: str, factory: Callable[[], Node], args: Sequence[str] | None,
                 prog: str | None, body: Callable[[Node, RosSession], int] | None,
                 events_executor: bool) -> int:
    """:func:`run_node` with the speed machinery on (``name``: the command for error lines)."""
    try:
        session = RosSession(args, events_executor=events_executor)
    except Exception as e:  # rcl refuses the arguments, e.g. an unparsable --params-file
        return report_input_error(name, e)
    with session:
        try:
            node = session.add(factory())
            if body is not None:
                return body(node, session)
            session.spin_until(lambda: False)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except (*INPUT_ERRORS, ParameterException) as e:  # bad input: say why, exit 2
            return report_input_error(name, e)
        except Exception as e:  # startup failure: say why, exit 1
            prefix = f"{prog}:" if prog else f"[fatal] {type(e).__name__}:"
            print(f"{prefix} {e}", file=sys.stderr, flush=True)
            return 1
    return 0
