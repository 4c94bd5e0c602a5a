"""The ROS experiment: three node processes, a monitor + recorder in this process.

Starts ``robot_sim``, ``ilc_learner`` and ``topt_planner`` as separate OS processes on a private
``ROS_DOMAIN_ID`` (discovery on localhost unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise), all with the scenario's params file. This process runs a monitor node (collects the
per-iteration figures from ``/diagnostics``) and the MCAP recorder, prints a progress line per
iteration, and stops on the stop rule, on a planner error, on a timeout or on Ctrl-C. A node that
dies is started again with the same command line and says so (``respawn``; without it the
experiment stops, naming the node and why); the learner's and the simulator's error reports are
faults the planner's retry repairs, listed in summary.json. Each node keeps its state in
``OUT/state/<node>.state``, so a respawned node goes on where it stopped. Every child is then
stopped (SIGINT, SIGTERM, SIGKILL).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from ilc_recording.recorder import RunRecorder
from ilc_ros_common.topics import (
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    TRAJECTORY_TOPIC,
)
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ilc_experiment.convergence import StopRule
from ilc_experiment.diagnostics_collector import DiagnosticsCollector
from ilc_experiment.process_group import ProcessGroup
from ilc_experiment.scenario import Scenario
from ilc_experiment.summary import (
    ExperimentSummary,
    IterationRecord,
    OracleRecord,
    progress_line,
)

NODES = (("robot_sim", "robot_sim.sim_node", False),
         ("ilc_learner", "ilc_learner.learner_node", True),
         ("topt_planner", "topt_planner.planner_node", True))


@dataclass
class RosOptions:
    """How to run the nodes: domain id, pacing, timeout (s of wall time without progress)."""

    domain_id: int
    realtime_factor: float = 0.0
    stall_timeout_s: float = 120.0
    record: bool = True
    respawn: bool = True
    max_respawns: int = 10
    retry_timeout_s: float = 10.0


def default_domain_id() -> int:
    """A private domain id for this run (ROS_DOMAIN_ID if set, else derived from the pid)."""
    env = os.environ.get("ROS_DOMAIN_ID")
    if env and env.isdigit():
        return int(env)
    return 1 + os.getpid() % 100


def revision() -> str:
    """``git describe`` of the project (or 'unknown')."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True,
                             text=True, timeout=5, cwd=Path(__file__).resolve().parent)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


class Monitor(Node):
    """Collects the nodes' diagnostics into iteration records."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ilc_experiment_monitor", **kwargs)
        self.collector = DiagnosticsCollector()
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag,
                                 DIAGNOSTICS_QOS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.collector.add_status(st)


def node_argv(module: str, params_file: Path, use_sim_time: bool, extra: list[str]) -> list[str]:
    return [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file),
            "-p", f"use_sim_time:={'true' if use_sim_time else 'false'}", *extra]


#: Publishers this process must have discovered before the run starts: (topic, count).
NODE_PUBLISHERS = ((TRAJECTORY_TOPIC, 1), (JOINT_STATES_TOPIC, 1), (CORRECTION_TOPIC, 1),
                   (DIAGNOSTICS_TOPIC, len(NODES)))


def wait_for_nodes(executor: SingleThreadedExecutor, node: Node, group: ProcessGroup,
                   stop: dict, timeout_s: float) -> bool:
    """Spin until ``node`` has discovered the publishers of all nodes (:data:`NODE_PUBLISHERS`);
    False after ``timeout_s`` s, when a child died or on a signal (the caller reports those)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if all(node.count_publishers(t) >= k for t, k in NODE_PUBLISHERS):
            return True
        if group.dead() or stop["signal"] is not None:
            return False
        executor.spin_once(timeout_sec=0.05)
    return False


def finish_recording(executor: SingleThreadedExecutor, recorder: RunRecorder, iteration: int,
                     timeout_s: float = 5.0) -> None:
    """Spin until the recorder has closed run ``iteration`` (its model correction arrived), at
    most ``timeout_s`` s, while the nodes still run: the runner sees the learner's report before
    the correction, and stopping the learner first lost it (the run ended ``stopped``)."""
    end = time.monotonic() + timeout_s
    while iteration in recorder.open_iterations and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


RECORDER_NODE = "run_recorder"
PLANNER_REPORT = "topt_planner: plan"


def state_dir(out_dir: Path) -> Path:
    """Where the nodes keep their state files (one per node)."""
    return Path(out_dir) / "state"


def run_ros(scenario: Scenario, rule: StopRule, out_dir: Path, options: RosOptions,
            oracle: OracleRecord | None = None, echo=print,
            done: list[IterationRecord] | None = None) -> ExperimentSummary:
    """Run the experiment with ROS nodes; returns the summary (figures from /diagnostics).
    ``done``: iterations of an earlier, resumed part (the nodes resume from ``state_dir``)."""
    summary = ExperimentSummary(scenario=dict(scenario.params), mode="ros", oracle=oracle,
                                iterations=list(done or []))
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(options.domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_LOG_DIR", str(out_dir / "logs" / "ros"))
    env["PYTHONUNBUFFERED"] = "1"
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", env["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    group = ProcessGroup(env, out_dir / "logs")
    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=options.domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor(context=ctx)
    monitor = Monitor(context=ctx)
    recorder = None
    nodes = [monitor]
    try:
        executor.add_node(monitor)
        # Nothing is published before its consumers are matched (DDS discovery between two
        # processes can take seconds): the simulator's clock starts once the learner (and the
        # recorder) listen to joint_states, the planner publishes iteration 0 once simulator,
        # learner (and recorder) listen to the reference, and the recorder is created once this
        # process has discovered every node (else it can miss the first correction).
        n_rec = 1 if options.record else 0
        gate = ",".join(["robot_sim", "ilc_learner"] + ([RECORDER_NODE] if n_rec else []))
        states = state_dir(out_dir)
        extra = {"robot_sim": ["-p", f"sim.realtime_factor:={float(options.realtime_factor)}",
                               "-p", f"sim.wait_for_subscribers:={1 + n_rec}",
                               "-p", f"sim.state_file:={states / 'robot_sim.state'}"],
                 "ilc_learner": ["-p", f"learner.state_file:={states / 'ilc_learner.state'}"],
                 "topt_planner": ["-p", f"planner.wait_for_subscribers:={2 + n_rec}",
                                  "-p", f"planner.wait_for_nodes:={gate}",
                                  "-p", f"planner.retry_timeout:={options.retry_timeout_s}",
                                  "-p", f"planner.state_file:={states / 'topt_planner.state'}"]}
        for name, module, sim_time in NODES:
            group.start(name, node_argv(module, scenario.file, sim_time, extra.get(name, [])))
            echo(f"started {name} (pid {group.children[-1].proc.pid})")
        if options.record:
            from ilc_experiment.bag_report import recording_metadata

            wait_for_nodes(executor, monitor, group, stop, options.stall_timeout_s)
            recorder = RunRecorder(out_dir / "bags", scenario=scenario.name, revision=revision(),
                                   metadata=recording_metadata(summary.scenario, oracle, rule),
                                   node_name=RECORDER_NODE, context=ctx)
            nodes.append(recorder)
            executor.add_node(recorder)
        last_progress = time.monotonic()
        while True:
            executor.spin_once(timeout_sec=0.05)
            col = monitor.collector
            for rec in col.pop_completed():
                summary.iterations.append(rec)
                echo(progress_line(rec, oracle))
                last_progress = time.monotonic()
            for retry in col.retries[len(summary.retries):]:
                summary.retries.append(retry)
                echo(f"retry: {retry['reason']}")
            errors = col.pop_errors()
            fatal = [e for e in errors if e.startswith(PLANNER_REPORT)]
            for e in errors:
                if e not in fatal:
                    summary.faults.append(e)
                    echo(f"fault (the run is repeated): {e}")
            if fatal:
                summary.stop_reason = "error reported: " + "; ".join(fatal)
                echo(summary.stop_reason)
                break
            done, why = rule.should_stop(summary.iterations)
            if done:
                summary.stop_reason = why
                summary.converged = why.startswith("converged")
                if recorder is not None and summary.iterations:
                    finish_recording(executor, recorder, summary.iterations[-1].iteration)
                break
            dead = group.dead()
            if dead and options.respawn and all(
                    group.child(n).respawns < options.max_respawns for n, _, _ in dead):
                for name, code, _log in dead:
                    child = group.respawn(name)
                    summary.respawns.append({"node": name, "exit_code": code,
                                             "respawn": child.respawns})
                    echo(f"node {name} died (exit code {code}); respawned {name} "
                         f"(pid {child.proc.pid}), respawn {child.respawns}")
                last_progress = time.monotonic()
                dead = []
            if dead:
                name, code, log = dead[0]
                summary.stop_reason = f"node {name} died (exit code {code})"
                if options.respawn:
                    summary.stop_reason += f" after {options.max_respawns} respawns"
                echo(f"{summary.stop_reason}; last lines of its log:\n{log}")
                break
            if stop["signal"] is not None:
                summary.stop_reason = f"interrupted by signal {stop['signal']}"
                echo(summary.stop_reason)
                break
            if time.monotonic() - last_progress > options.stall_timeout_s:
                summary.stop_reason = (f"no iteration completed for {options.stall_timeout_s:.0f}"
                                       " s")
                echo(summary.stop_reason)
                break
    finally:
        codes = group.stop()
        bad = {k: v for k, v in codes.items() if v not in (0, -2, -15)}
        if bad:
            echo(f"node exit codes: {codes}")
        # Let the recorder take the last messages, then close its files.
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
        for n in nodes:
            if isinstance(n, RunRecorder):
                n.stop()
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for s, h in old.items():
            signal.signal(s, h)
    return summary
