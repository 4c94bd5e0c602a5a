"""pytest plugin (``-p ilc_ros_common.testing``): a ROS harness on a private domain.

Real rclpy over DDS, discovery on localhost only (docs/architecture.md). Each test module that
uses ROS sets ``DOMAIN_ID`` (its own id in 70-79); ``ros`` is a :class:`RosHarness` on that
domain (own context, one SingleThreadedExecutor spinning in a thread), ``make_ros`` makes more
(another domain, or a params file for the nodes). Clean-up order: executor shutdown -> join
thread -> destroy nodes -> shut the context down.


The test modules are imported with ``--import-mode=importlib`` and cannot import this file:
they get everything through the fixtures and the harness' methods.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


class RosHarness:
    """One rclpy context on ``domain_id`` (``params_file``: a ROS params file for every node
    of the context), one SingleThreadedExecutor spinning in a thread, the nodes added."""

    def __init__(self, domain_id: int, params_file: Path | None = None) -> None:
        args = ["ilc_test"]
        if params_file is not None:
            args += ["--ros-args", "--params-file", str(params_file)]
        self.domain_id = domain_id
        self.context = Context()
        rclpy.init(args=args, context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Node] = []
        self.thread = threading.Thread(target=self._spin, name="ros-executor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # executor shut down
            pass

    def add(self, node: Node) -> Node:
        """Spin ``node`` (destroyed at close)."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove(self, node: Node) -> None:
        """Stop spinning ``node`` and destroy it now."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def env(self) -> dict[str, str]:
        """Environment for a child process on this harness' domain."""
        return dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id))

    @staticmethod
    def wait_for(cond: Callable[[], object], timeout: float = 5.0) -> bool:
        """Poll ``cond`` every 10 ms until truthy or ``timeout`` s passed; its last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            time.sleep(0.01)
        return bool(cond())

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join(timeout=5)
        for node in reversed(self.nodes):
            node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture(scope="session", autouse=True)
def ros_environment(tmp_path_factory) -> Iterator[None]:
    """Localhost discovery and ROS logs under the session's tmp dir (read at rclpy.init, and
    inherited by the child processes the tests start)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        if not os.environ.get("ROS_LOG_DIR"):
            mp.setenv("ROS_LOG_DIR", str(tmp_path_factory.getbasetemp() / "ros_log"))
        yield


@pytest.fixture
def make_ros(request) -> Iterator[Callable[..., RosHarness]]:
    """Factory ``make_ros(domain_id=<module DOMAIN_ID>, params_file=None)``; closes all."""
    made: list[RosHarness] = []

    def factory(domain_id: int | None = None, params_file: Path | None = None) -> RosHarness:
        h = RosHarness(request.module.DOMAIN_ID if domain_id is None else domain_id,
                       params_file)
        made.append(h)
        return h

    yield factory
    for h in reversed(made):
        h.close()


@pytest.fixture
def ros(make_ros) -> RosHarness:
    """A harness on the test module's ``DOMAIN_ID``."""
    return make_ros()
