"""Shared helpers of the ROS integration tests (real rclpy over DDS, discovery on localhost).

Each test gets its own rclpy :class:`~rclpy.context.Context` on its own ``ROS_DOMAIN_ID`` (80-99,
one per test, so test files can run side by side), one ``SingleThreadedExecutor`` spinning all of
the test's nodes on a background thread, and a :class:`Probe` node that records what the nodes
publish. Clean-up order (docs/architecture.md): executor shutdown -> join thread -> destroy nodes ->
shut the context down. A callback that raises ends the spin thread; :attr:`RosHarness.error`
keeps the exception, so "the node survived" is checked by :meth:`RosHarness.assert_alive`.

The test modules are imported with ``--import-mode=importlib`` and cannot import this file: they
get everything through the ``ros`` fixture (a :class:`RosHarness` factory) and its methods.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ilc_ros_common.conversions import diagnostic_level, diagnostic_values
from ilc_ros_common.topics import (
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_QOS,
    JOINT_STATES_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "packages" / "ilc_bringup" / "config"


def wait_for(predicate: Callable[[], object], timeout_s: float, what: str,
             harness: RosHarness | None = None) -> object:
    """Poll ``predicate`` until truthy (returns its value); fail after ``timeout_s`` wall s.

    With ``harness``, fail at once if its executor thread died (a callback raised).
    """
    end = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if harness is not None:
            harness.assert_alive()
        if time.monotonic() > end:
            pytest.fail(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(0.01)


class Probe(Node):
    """Test node: records /diagnostics statuses, joint_states, corrections and references; can
    publish references, joint states and corrections like the real nodes (same QoS)."""

    def __init__(self, context: Context) -> None:
        super().__init__("integration_probe", context=context)
        self.lock = threading.Lock()
        self.statuses: list[DiagnosticStatus] = []
        self.joint_states: list[JointState] = []
        self.corrections: list[Float64MultiArray] = []
        self.trajectories: list[JointTrajectory] = []
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag,
                                 DIAGNOSTICS_QOS)
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._keep(self.joint_states),
                                 JOINT_STATES_QOS)
        self.create_subscription(Float64MultiArray, CORRECTION_TOPIC,
                                 self._keep(self.corrections), CORRECTION_QOS)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self._keep(self.trajectories),
                                 TRAJECTORY_QOS)
        self.pub_traj = self.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, TRAJECTORY_QOS)
        self.pub_js = self.create_publisher(JointState, JOINT_STATES_TOPIC, JOINT_STATES_QOS)
        self.pub_corr = self.create_publisher(Float64MultiArray, CORRECTION_TOPIC, CORRECTION_QOS)

    def _keep(self, store: list) -> Callable:
        def cb(msg) -> None:
            with self.lock:
                store.append(msg)
        return cb

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            self.statuses.extend(msg.status)

    def snapshot(self, store: list) -> list:
        with self.lock:
            return list(store)

    def reports(self, name: str, level: bytes | int | None = None, since: int = 0
                ) -> list[DiagnosticStatus]:
        """Statuses named ``name`` (optionally of ``level``) from index ``since`` on."""
        with self.lock:
            sts = self.statuses[since:]
        want = None if level is None else diagnostic_level(level)
        return [s for s in sts if s.name == name and (want is None or diagnostic_level(s) == want)]

    def wait_report(self, name: str, level: bytes | int, since: int, timeout_s: float,
                    harness: RosHarness | None = None) -> DiagnosticStatus:
        """First status ``name``/``level`` published after index ``since``."""
        found = wait_for(lambda: self.reports(name, level, since), timeout_s,
                         f"a level-{diagnostic_level(level)} '{name}' report", harness)
        return found[0]

    @staticmethod
    def values(status: DiagnosticStatus) -> dict[str, str]:
        return diagnostic_values(status)

    @staticmethod
    def level(status: DiagnosticStatus) -> int:
        return diagnostic_level(status)


class RosHarness:
    """One test's rclpy context (own domain id), executor thread and nodes."""

    def __init__(self, domain_id: int, params_file: Path | None = None) -> None:
        args = ["integration_test"]
        if params_file is not None:
            args += ["--ros-args", "--params-file", str(params_file)]
        self.context = Context()
        rclpy.init(args=args, context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Node] = []
        self.thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def add(self, node: Node) -> Node:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def probe(self) -> Probe:
        """A :class:`Probe` on this context, added to the executor."""
        return self.add(Probe(self.context))

    def wait_for(self, predicate: Callable[[], object], timeout_s: float, what: str) -> object:
        """:func:`wait_for` that fails at once if a node callback raised."""
        return wait_for(predicate, timeout_s, what, self)

    @staticmethod
    def sim_time_on() -> list[Parameter]:
        """Parameter override: ``use_sim_time`` (the simulator's /clock drives the node)."""
        return [Parameter("use_sim_time", Parameter.Type.BOOL, True)]

    def start(self) -> None:
        self.thread = threading.Thread(target=self._spin, name="ros-executor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except BaseException as e:  # a callback raised: the node would have crashed
            self.error = e

    def assert_alive(self) -> None:
        """Fail if a node callback raised (the executor thread ended with an exception)."""
        if self.error is not None:
            raise AssertionError(f"a node callback raised {type(self.error).__name__}: "
                                 f"{self.error}") from self.error
        assert self.thread is not None and self.thread.is_alive(), "executor thread stopped"

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        if self.thread is not None:
            self.thread.join(timeout=10.0)
        for n in self.nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)
        assert self.thread is None or not self.thread.is_alive(), "executor thread still running"


@pytest.fixture
def ros_env(monkeypatch, tmp_path_factory) -> None:
    """DDS discovery on this machine only (docs/architecture.md), ROS logs under the test tmp."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not os.environ.get("ROS_LOG_DIR"):
        monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path_factory.getbasetemp() / "ros_log"))


@pytest.fixture
def ros(ros_env):
    """Factory ``ros(domain_id, params_file=None) -> RosHarness``; closes every harness after."""
    made: list[RosHarness] = []

    def factory(domain_id: int, params_file: Path | None = None) -> RosHarness:
        h = RosHarness(domain_id, params_file)
        made.append(h)
        return h

    yield factory
    for h in made:
        h.close()


@pytest.fixture
def planar2_file() -> Path:
    """The 2-DOF test scenario's params file."""
    return CONFIG_DIR / "planar2_payload.yaml"
