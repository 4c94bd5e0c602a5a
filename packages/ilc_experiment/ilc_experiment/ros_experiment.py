"""The ROS experiment: three node processes, a monitor + recorder in this process.

Starts ``robot_sim``, ``ilc_learner`` and ``topt_planner`` as separate OS processes on a private
``ROS_DOMAIN_ID`` (discovery on localhost unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise), all with the scenario's params file. This process runs a monitor node (collects the
per-iteration figures from ``/diagnostics``) and the MCAP recorder, prints a progress line per
iteration, and stops on the stop rule, on an error report, when a node dies (saying which and
why), on a timeout or on Ctrl-C. Every child is then stopped (SIGINT, SIGTERM, SIGKILL).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from ilc_recording.recorder import RunRecorder
from ilc_ros_common.node_main import RosSession
from ilc_ros_common.topics import (
    CORRECTION_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    TRAJECTORY_TOPIC,
)
from rclpy.node import Node

from ilc_experiment.convergence import StopRule
from ilc_experiment.diagnostics_collector import DiagnosticsCollector
from ilc_experiment.process_group import ProcessGroup
from ilc_experiment.scenario import Scenario
from ilc_experiment.stop_decision import StopDecision, StopKind
from ilc_experiment.summary import ExperimentSummary, OracleRecord, progress_line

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


def wait_for_nodes(session: RosSession, node: Node, group: ProcessGroup,
                   timeout_s: float) -> bool:
    """Spin until ``node`` has discovered the publishers of all nodes (:data:`NODE_PUBLISHERS`);
    False after ``timeout_s`` s, when a child died or on a signal (the caller reports those)."""
    def ready() -> bool:
        return all(node.count_publishers(t) >= k for t, k in NODE_PUBLISHERS)

    return session.spin_until(lambda: ready() or group.dead(), timeout_s) and ready()


def finish_recording(session: RosSession, recorder: RunRecorder, iteration: int,
                     timeout_s: float = 5.0) -> None:
    """Spin until the recorder has closed run ``iteration`` (its model correction arrived), at
    most ``timeout_s`` s, while the nodes still run: the runner sees the learner's report before
    the correction, and stopping the learner first lost it (the run ended ``stopped``)."""
    session.spin_until(lambda: iteration not in recorder.open_iterations, timeout_s)


def run_ros(scenario: Scenario, rule: StopRule, out_dir: Path, options: RosOptions,
            oracle: OracleRecord | None = None, echo=print) -> ExperimentSummary:
    """Run the experiment with ROS nodes; returns the summary (figures from /diagnostics)."""
    summary = ExperimentSummary(scenario=dict(scenario.params), mode="ros", oracle=oracle)
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(options.domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_LOG_DIR", str(out_dir / "logs" / "ros"))
    env["PYTHONUNBUFFERED"] = "1"
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", env["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    group = ProcessGroup(env, out_dir / "logs")
    # One init/signal/shutdown path with the node processes (ilc_ros_common.node_main): a
    # signal sets session.signal, the loop below sees it; closing the session destroys the
    # monitor and the recorder (which finishes its files) and shuts the context down.
    with RosSession(domain_id=options.domain_id, context=rclpy.Context()) as session:
        monitor = session.add(Monitor(context=session.context))
        recorder = None
        try:
            # Nothing is published before its consumers are matched (DDS discovery between two
            # processes can take seconds): the simulator's clock starts once the learner (and
            # the recorder) listen to joint_states, the planner publishes iteration 0 once
            # simulator, learner (and recorder) listen to the reference, and the recorder is
            # created once this process has discovered every node (else it can miss the first
            # correction).
            n_rec = 1 if options.record else 0
            extra = {"robot_sim": ["-p", f"sim.realtime_factor:={float(options.realtime_factor)}",
                                   "-p", f"sim.wait_for_subscribers:={1 + n_rec}"],
                     "topt_planner": ["-p", f"planner.wait_for_subscribers:={2 + n_rec}"]}
            for name, module, sim_time in NODES:
                group.start(name, node_argv(module, scenario.file, sim_time, extra.get(name, [])))
                echo(f"started {name} (pid {group.children[-1].proc.pid})")
            if options.record:
                from ilc_experiment.bag_report import recording_metadata

                wait_for_nodes(session, monitor, group, options.stall_timeout_s)
                recorder = session.add(RunRecorder(
                    out_dir / "bags", scenario=scenario.name, revision=revision(),
                    metadata=recording_metadata(summary.scenario, oracle, rule),
                    context=session.context))
            last_progress = time.monotonic()
            while True:
                session.spin_once()
                col = monitor.collector
                for rec in col.pop_completed():
                    summary.iterations.append(rec)
                    echo(progress_line(rec, oracle))
                    last_progress = time.monotonic()
                errors = col.pop_errors()
                if errors:
                    summary.stop = StopDecision(StopKind.ERROR_REPORTED,
                                                "error reported: " + "; ".join(errors))
                    echo(summary.stop_reason)
                    break
                summary.stop = rule.should_stop(summary.iterations)
                if summary.stop is not None:
                    if recorder is not None and summary.iterations:
                        finish_recording(session, recorder, summary.iterations[-1].iteration)
                    break
                dead = group.dead()
                if dead:
                    name, code, log = dead[0]
                    summary.stop = StopDecision(StopKind.NODE_DIED,
                                                f"node {name} died (exit code {code})")
                    echo(f"{summary.stop_reason}; last lines of its log:\n{log}")
                    break
                if session.signal is not None:
                    summary.stop = StopDecision(StopKind.INTERRUPTED,
                                                f"interrupted by signal {session.signal}")
                    echo(summary.stop_reason)
                    break
                if time.monotonic() - last_progress > options.stall_timeout_s:
                    summary.stop = StopDecision(StopKind.STALLED, "no iteration completed for "
                                                f"{options.stall_timeout_s:.0f} s")
                    echo(summary.stop_reason)
                    break
        finally:
            codes = group.stop()
            bad = {k: v for k, v in codes.items() if v not in (0, -2, -15)}
            if bad:
                echo(f"node exit codes: {codes}")
            # Let the recorder take the last messages before the session closes its files.
            t_end = time.monotonic() + 0.3
            while time.monotonic() < t_end:
                session.spin_once()
    return summary
