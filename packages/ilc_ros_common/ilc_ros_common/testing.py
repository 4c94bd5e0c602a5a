"""pytest plugin (``-p ilc_ros_common.testing``): the ROS test harness of both test roots.

Real rclpy over DDS, discovery on localhost only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
set for the whole session and inherited by child processes; ROS logs under the session's tmp
dir). A test gets a :class:`RosHarness` from ``ros`` (on its module's ``DOMAIN_ID``) or makes
them with ``make_ros(domain_id=None, params_file=None)``, each on its own rclpy context and
domain, so test files can run side by side (ids: package tests 70-79, integration tests 80-99).
A harness spins its nodes on one SingleThreadedExecutor in a background thread from the start.
:meth:`RosHarness.probe` adds a :class:`Probe` that records what the nodes publish and can
publish like them. A callback that raises ends the spin thread; the harness keeps the
exception, and :meth:`RosHarness.wait_for` / :meth:`RosHarness.assert_alive` fail on it ("the
node survived" is checked, not assumed). Clean-up order: executor shutdown -> join thread ->
destroy nodes -> shut the context down.

The test modules are imported with ``--import-mode=importlib``; they get the harness through
the fixtures and its methods.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ilc_interfaces.msg import ModelCorrection
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ilc_ros_common import topics
from ilc_ros_common.diagnostics import diagnostic_level, diagnostic_values


class Probe(Node):
    """Test node: records /diagnostics statuses, joint_states, corrections and references; can
    publish references, joint states and corrections like the real nodes (same QoS)."""

    def __init__(self, context: Context, node_name: str = "integration_probe") -> None:
        super().__init__(node_name, context=context)
        self.lock = threading.Lock()
        self.statuses: list[DiagnosticStatus] = []
        self.joint_states: list[JointState] = []
        self.corrections: list[ModelCorrection] = []
        self.trajectories: list[JointTrajectory] = []
        t = topics
        self.create_subscription(DiagnosticArray, t.DIAGNOSTICS_TOPIC, self._on_diag,
                                 t.DIAGNOSTICS_QOS)
        self.create_subscription(JointState, t.JOINT_STATES_TOPIC, self._keep(self.joint_states),
                                 t.JOINT_STATES_QOS)
        self.create_subscription(ModelCorrection, t.CORRECTION_TOPIC,
                                 self._keep(self.corrections), t.CORRECTION_QOS)
        self.create_subscription(JointTrajectory, t.TRAJECTORY_TOPIC,
                                 self._keep(self.trajectories), t.TRAJECTORY_QOS)
        self.pub_traj = self.create_publisher(JointTrajectory, t.TRAJECTORY_TOPIC,
                                              t.TRAJECTORY_QOS)
        self.pub_js = self.create_publisher(JointState, t.JOINT_STATES_TOPIC, t.JOINT_STATES_QOS)
        self.pub_corr = self.create_publisher(ModelCorrection, t.CORRECTION_TOPIC,
                                              t.CORRECTION_QOS)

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
        """First status ``name``/``level`` published after index ``since`` (fails the test
        after ``timeout_s`` s, or at once if ``harness``' spin thread died)."""
        what = f"a level-{diagnostic_level(level)} '{name}' report"
        found = wait_until(lambda: self.reports(name, level, since), timeout_s, what, harness)
        return found[0]

    @staticmethod
    def values(status: DiagnosticStatus) -> dict[str, str]:
        return diagnostic_values(status)

    @staticmethod
    def level(status: DiagnosticStatus) -> int:
        return diagnostic_level(status)


def wait_until(cond: Callable[[], object], timeout_s: float = 5.0, what: str | None = None,
               harness: RosHarness | None = None) -> object:
    """Poll ``cond`` every 10 ms until truthy (returns its value). On timeout: fail the test
    naming ``what``, or (``what`` None) return the last falsy value. With ``harness``, fail at
    once if its spin thread died (a node callback raised)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = cond()
        if value:
            return value
        if harness is not None:
            harness.assert_alive()
        if time.monotonic() > deadline:
            if what is not None:
                pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}")
            return value
        time.sleep(0.01)


class RosHarness:
    """One rclpy context on ``domain_id`` (``params_file``: a ROS params file for every node
    of the context), one SingleThreadedExecutor spinning in a thread from the start, the nodes
    added."""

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
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._spin, name="ros-executor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except BaseException as e:  # a callback raised: the node would have crashed
            self.error = e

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

    def probe(self) -> Probe:
        """A :class:`Probe` on this context, spinning."""
        return self.add(Probe(self.context))

    def env(self) -> dict[str, str]:
        """Environment for a child process on this harness' domain."""
        return dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id))

    @staticmethod
    def sim_time_on() -> list[Parameter]:
        """Parameter override: ``use_sim_time`` (the simulator's /clock drives the node)."""
        return [Parameter("use_sim_time", Parameter.Type.BOOL, True)]

    def wait_for(self, cond: Callable[[], object], timeout: float = 5.0,
                 what: str | None = None) -> object:
        """:func:`wait_until` on this harness: truthy value of ``cond``; on timeout the test
        fails naming ``what`` (or, without ``what``, the falsy value is returned); fails at
        once if a node callback raised."""
        return wait_until(cond, timeout, what, self)

    def wait_for_records(self, collector, count: int, timeout: float) -> list:
        """The records of at least ``count`` iterations from ``collector`` (a diagnostics
        collector: ``errors``, ``pop_completed()``), waiting up to ``timeout`` s; an error
        report fails the test at once."""
        records: list = []

        def collected() -> bool:
            assert not collector.errors, f"error reports: {collector.errors}"
            records.extend(collector.pop_completed())
            return len(records) >= count

        self.wait_for(collected, timeout, f"{count} iterations on /diagnostics")
        return records

    def assert_alive(self) -> None:
        """Fail if a node callback raised (the executor thread ended with an exception)."""
        if self.error is not None:
            raise AssertionError(f"a node callback raised {type(self.error).__name__}: "
                                 f"{self.error}") from self.error
        assert self.thread.is_alive(), "executor thread stopped"

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(timeout=10.0)
        for node in reversed(self.nodes):
            node.destroy_node()
        self.context.try_shutdown()
        assert not self.thread.is_alive(), "executor thread still running"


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
