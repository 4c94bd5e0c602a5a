"""The ROS experiment: three node processes, a monitor + recorder in this process.

Starts ``robot_sim``, ``ilc_learner`` and ``topt_planner`` as separate OS processes on a private
``ROS_DOMAIN_ID`` (discovery on localhost unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise), all with the scenario's params file. This process runs a monitor node (collects the
per-iteration figures from ``/diagnostics``) and the MCAP recorder (on its own executor thread),
prints a progress line per iteration, and stops on the stop rule, on a planner error, on a
timeout or on Ctrl-C. A node that dies is started again with the same command line and says so
(``respawn``; without it the experiment stops, naming the node and why); the learner's and the
simulator's error reports are faults the planner's retry repairs, listed in summary.json. Each
node keeps its state in ``OUT/state/<node>.state``, so a respawned node goes on where it stopped.
Every child is then stopped (SIGINT, SIGTERM, SIGKILL). The oracle can be computed on a thread
once the first reference is out, so that it does not compete with the node processes' start-up
(progress lines show the gap to T* once it is known).

Against an external robot (``RosOptions.robot == "external"``) no simulator is started: the
runner waits for the robot (a ``joint_states`` publisher and a subscriber on the trajectory
topic), shows the first motion and asks once (:mod:`ilc_experiment.motion_consent`), then starts
the learner and the planner. The run figures come from the joint states and references
(:mod:`ilc_experiment.recorded_figures`), the planner runs on the robot's ``/clock`` when it
publishes one and on system time otherwise, and safe start is on unless the scenario says
otherwise (:mod:`ilc_experiment.external_robot`).
"""

from __future__ import annotations

import math
import os
import resource
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from ilc_recording.recorder import RunRecorder
from ilc_ros_common import speedups
from ilc_ros_common.dds_discovery import PROFILES_ENV, TRANSPORT_ENV, discovery_env
from ilc_ros_common.diagnostics import diagnostic_level, diagnostic_msg, diagnostic_values
from ilc_ros_common.diagnostics_contract import (
    END_TIME_KEY,
    ITERATION_KEY,
    LEARNER_STATUS,
    PLANNER_STATUS,
)
from ilc_ros_common.node_main import RosSession
from ilc_ros_common.run_identity import tagged_approach
from ilc_ros_common.speedups.cdr_header import cdr_frame_id
from ilc_ros_common.speedups.profile import PROFILE_TOPIC
from ilc_ros_common.subscriptions import subscribe_draining
from ilc_ros_common.topics import (
    CLOCK_TOPIC,
    DIAGNOSTICS_QOS,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_QOS,
    JOINT_STATES_TOPIC,
    TRAJECTORY_QOS,
    TRAJECTORY_TOPIC,
)
from ilc_ros_common.wire import IncomingReference, subscribe_references
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from robot_path.joint_selection import JointSelectionError
from robot_path.params import controller_period
from robot_path.reference import ReferenceError
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ilc_experiment.convergence import StopRule
from ilc_experiment.diagnostics_collector import EXTERNAL_STATUS_FIGURES, DiagnosticsCollector
from ilc_experiment.external_robot import (
    EXTERNAL_DEFAULTS,
    NoRobotError,
    first_motion_preview,
    robot_ready,
)
from ilc_experiment.loop_profile import SIM, LoopProfile
from ilc_experiment.motion_consent import ask_once
from ilc_experiment.process_group import ProcessGroup
from ilc_experiment.recorded_figures import RECORDED_RUN_STATUS, RecordedRunFigures
from ilc_experiment.scenario import Scenario
from ilc_experiment.stop_decision import StopDecision, StopKind
from ilc_experiment.summary import (
    ExperimentSummary,
    IterationRecord,
    OracleRecord,
    progress_line,
)

#: Start delay of the references when unpaced, s at least: the unpaced simulator jumps through
#: it at no wall-time cost, and it must cover planning, the reference's delivery and the learner's
#: and planner's lag behind /clock on a loaded machine.
UNPACED_START_DELAY_S = 2.0

#: (name, module, use_sim_time). The learner reads no ROS clock (its runs are cut by the joint
#: states' stamps, its deadline is steady time), so it does not take /clock either.
NODES = (("robot_sim", "robot_sim.sim_node", False),
         ("ilc_learner", "ilc_learner.learner_node", False),
         ("topt_planner", "topt_planner.planner_node", True))
#: The nodes started against an external robot (the robot is not started): the planner's
#: use_sim_time is true only when the robot publishes /clock.
EXTERNAL_NODES = NODES[1:]
#: Wall s given to an external robot's joint_states writer to match the learner's reader once
#: the learner is on the graph (a robot's participant, configured as its vendor ships it,
#: repairs a missed match on its heartbeat, about 3 s by default), before the planner starts.
LEARNER_MATCH_S = 3.0
#: Joint states stamped further than this (s) from system time come from a robot on a clock of
#: its own: the runner waits for its /clock.
SYSTEM_CLOCK_SKEW_S = 60.0
#: Wall s the recorder is given for the runner's figures of the last run before it stops.
RECORD_OWN_STATUS_S = 0.5
#: Wall s after the learner's report on a run within which the joint states must reach the
#: run's end (else its figures are taken from what came).
FIGURES_WAIT_S = 5.0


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
    #: CPU priority of the learner below the others (``nice`` increment, 0: none; None: 10 when
    #: the processes are left to the scheduler, else 0; ilc_ros_common.speedups.runner).
    learner_nice: int | None = None
    #: The same for this process's threads but its main one (the recorder, the oracle, DDS's):
    #: none is on the loop's critical path; the main thread (monitor, node start) keeps its
    #: priority, and so do the nodes it starts.
    helper_nice: int = 10
    #: With two CPUs or more, the simulator runs alone on the first while a run goes, the other
    #: nodes and this process on the rest (ilc_ros_common.speedups.cpu_placement).
    pin_cpus: bool = True
    #: "sim": start the simulator; "external": command the robot on the ROS graph.
    robot: str = "sim"
    #: external robot: move without asking (``--yes``).
    yes: bool = False
    #: external robot: wall s to wait for it before giving up.
    robot_timeout_s: float = 60.0
    #: TCP port of the live Foxglove server (``ilc_foxglove``, one more node process; None:
    #: none). The first reference and the clock wait for it as for the recorder.
    foxglove_port: int | None = None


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
    """Collects the nodes' diagnostics into iteration records, and notes for ``profile`` when each
    reference and report arrives (the reference is taken raw: only its arrival counts); with
    ``figures``, also the nodes' profile reports."""

    def __init__(self, profile: LoopProfile | None = None, figures: bool = False,
                 external: RecordedRunFigures | None = None, **kwargs) -> None:
        super().__init__("ilc_experiment_monitor", **kwargs)
        self.collector = DiagnosticsCollector(
            figures=dict(EXTERNAL_STATUS_FIGURES)) if external is not None else \
            DiagnosticsCollector()
        self.profile = profile
        #: external robot: the run figures from joint states and references, the iterations the
        #: learner reported on whose figures are due (iteration -> wall time of the report) and
        #: the problems with the robot's joint states (one line each, once).
        self.external = external
        self.figures_due: dict[int, float] = {}
        self.joint_state_problems: list[str] = []
        if external is not None:
            subscribe_draining(self, JointState, JOINT_STATES_TOPIC, self._on_joint_state,
                               JOINT_STATES_QOS)
            self._reference_subs = subscribe_references(self, self._on_robot_reference)
            self._figures_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                      DIAGNOSTICS_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag,
                                 DIAGNOSTICS_QOS)
        if profile is not None:
            self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self._on_reference,
                                     TRAJECTORY_QOS, raw=True)
            if figures:
                self.create_subscription(DiagnosticArray, PROFILE_TOPIC, self._on_profile, 10)

    def _on_reference(self, data: bytes) -> None:
        approach = tagged_approach(cdr_frame_id(data)) is not None
        self.profile.add_reference(time.monotonic(), approach)

    def _on_profile(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            values = diagnostic_values(st)
            if values.get(ITERATION_KEY, "").isdigit():
                self.profile.add_figures(st.name, int(values[ITERATION_KEY]), values)

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            self.external.joint_state(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec,
                                      msg.name, msg.position, msg.velocity, msg.effort)
        except JointSelectionError as e:
            if str(e) not in self.joint_state_problems:
                self.joint_state_problems.append(str(e))

    def _on_robot_reference(self, incoming: IncomingReference) -> None:
        """External robot: a reference (run or approach) for the figures from the recordings."""
        try:
            ref, start = incoming.decode()
        except (ReferenceError, ValueError):
            return  # the learner refuses it, saying why
        self.external.reference(ref, start, incoming.frame_id)

    def due_figures(self, now: float) -> None:
        """External robot: the run figures of each iteration the learner reported on, once
        the joint states reach the run's end (or :data:`FIGURES_WAIT_S` after the report),
        into the collector and on ``/diagnostics`` (so that the run's recording holds them,
        stamped with the run's end)."""
        for k, t in sorted(self.figures_due.items()):
            if self.external.complete(k) or now - t > FIGURES_WAIT_S:
                del self.figures_due[k]
                msg = diagnostic_msg(self.external.run_end(k) or 0.0, RECORDED_RUN_STATUS,
                                     self.get_name(), "ok", "run figures from the joint states",
                                     {ITERATION_KEY: k, **self.external.figures(k)})
                self.collector.add_status(msg.status[0])
                self._figures_pub.publish(msg)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for st in msg.status:
            self.collector.add_status(st)
            values = diagnostic_values(st)
            if (self.external is not None and st.name == LEARNER_STATUS
                    and diagnostic_level(st) == 0 and values.get(ITERATION_KEY, "").isdigit()):
                self.figures_due.setdefault(int(values[ITERATION_KEY]), now)
            if (self.profile is not None and diagnostic_level(st) == 0
                    and values.get(ITERATION_KEY, "").isdigit()):
                self.profile.add_report(st.name, int(values[ITERATION_KEY]), now, values)


def node_argv(module: str, params_file: Path, use_sim_time: bool, extra: list[str],
              nice: int = 0) -> list[str]:
    """The command line of a node process; ``nice`` > 0 runs it at that lower CPU priority
    (``nice -n``, the same process: it execs the interpreter). Where util-linux's ``setpriv``
    is found, the node gets SIGTERM when the runner's thread that started it dies
    (``--pdeathsig``, kept across the exec): a runner killed outright (SIGKILL, the OOM killer)
    leaves no node running on its domain. The nodes start in sessions of their own (a Ctrl-C
    reaches the runner, which stops them), so nothing else would stop them."""
    argv = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file),
            "-p", f"use_sim_time:={'true' if use_sim_time else 'false'}", *extra]
    tool = shutil.which("nice") if nice > 0 else None
    if tool:
        argv = [tool, "-n", str(int(nice)), *argv]
    guard = shutil.which("setpriv")
    return [guard, "--pdeathsig", "TERM", *argv] if guard else argv


def finish_recording(session: RosSession, recorder: RunRecorder, iteration: int,
                     until_s: float, timeout_s: float = 15.0) -> bool:
    """Spin until the recorder holds run ``iteration``'s model correction and its joint states up
    to stamp ``until_s`` (s), at most ``timeout_s`` s, while the nodes still run: the runner sees
    the learner's report before the correction, and stopping the learner first lost it (the run
    ended ``stopped``). True once it holds them."""
    until_ns = round(until_s * 1e9) if math.isfinite(until_s) else 0
    return session.spin_until(lambda: recorder.run_recorded(iteration, until_ns), timeout_s)


def wait_for_robot(session: RosSession, monitor: Monitor, timeout_s: float, echo=print
                   ) -> bool:
    """Spin until the external robot is on the graph (:func:`robot_ready`) and a joint state of
    the model's joints has come; raise :class:`NoRobotError` after ``timeout_s`` wall s (or on a
    signal) saying what is missing. Returns True when the robot publishes ``/clock``."""
    own = {monitor.get_name(), RECORDER_NODE}
    trajectory = monitor.resolve_topic_name(TRAJECTORY_TOPIC)
    joint_states = monitor.resolve_topic_name(JOINT_STATES_TOPIC)
    echo(f"waiting for the robot: a {joint_states} publisher and a subscriber on {trajectory} "
         f"(at most {timeout_s:g} s)")
    deadline = time.monotonic() + timeout_s
    missing = ""
    while time.monotonic() < deadline and session.signal is None:
        session.spin_once(0.05)
        ready, missing = robot_ready(
            [i.node_name for i in monitor.get_publishers_info_by_topic(joint_states)],
            [i.node_name for i in monitor.get_subscriptions_info_by_topic(trajectory)], own)
        stamp = monitor.external.newest_stamp()
        if ready and monitor.external.latest_position() is not None:
            clock = bool(monitor.get_publishers_info_by_topic(CLOCK_TOPIC))
            if clock or abs(stamp - time.time()) <= SYSTEM_CLOCK_SKEW_S:
                echo(f"robot found: joint states at {stamp:.3f} s, "
                     + ("on its /clock" if clock else "no /clock: system time"))
                return clock
            # Stamped on another clock than this machine's: the robot's /clock must be seen.
            missing = (f"the robot's /clock: its joint states are stamped {stamp:.3f} s, "
                       f"{stamp - time.time():+.0f} s from system time")
            continue
        if ready:
            missing = "a joint state of the model's joints " + (
                f"({monitor.joint_state_problems[-1]})" if monitor.joint_state_problems
                else "(none received)")
    if session.signal is not None:
        raise NoRobotError(f"interrupted by signal {session.signal} while waiting for the robot")
    raise NoRobotError(f"no robot within {timeout_s:g} s: missing {missing}")


def learner_listens(session: RosSession, monitor: Monitor, timeout_s: float, echo=print
                    ) -> None:
    """Spin until the learner subscribes ``joint_states`` on the graph, then
    :data:`LEARNER_MATCH_S` s more; raise :class:`NoRobotError` after ``timeout_s`` s."""
    topic = monitor.resolve_topic_name(JOINT_STATES_TOPIC)

    def listens() -> bool:
        return any(i.node_name == "ilc_learner"
                   for i in monitor.get_subscriptions_info_by_topic(topic))

    if not session.spin_until(listens, timeout_s):
        raise NoRobotError(f"the learner did not subscribe {topic} within {timeout_s:g} s")
    end = time.monotonic() + LEARNER_MATCH_S
    session.spin_until(lambda: time.monotonic() >= end)
    echo(f"ilc_learner subscribes {topic}")


def _spin(executor: SingleThreadedExecutor) -> None:
    try:
        executor.spin()
    except Exception:  # shut down from the main thread
        pass


RECORDER_NODE = "run_recorder"
FOXGLOVE_NODE = "ilc_foxglove"
PLANNER_REPORT = PLANNER_STATUS


def state_dir(out_dir: Path) -> Path:
    """Where the nodes keep their state files (one per node)."""
    return Path(out_dir) / "state"


def run_ros(scenario: Scenario, rule: StopRule, out_dir: Path, options: RosOptions,
            oracle: OracleRecord | Callable[[], OracleRecord | None] | None = None, echo=print,
            profile: LoopProfile | None = None,
            done: list[IterationRecord] | None = None) -> ExperimentSummary:
    """Run the experiment with ROS nodes; returns the summary (figures from /diagnostics).

    ``oracle`` may be a function: it is then computed on a thread once the first reference is
    out (or after the experiment if none came), not on the start-up path.
    ``profile`` (optional) receives the runner's timing view, the processes' peak memory and,
    given, the nodes' profile reports (:mod:`ilc_ros_common.speedups.profile`).
    ``done``: iterations of an earlier, resumed part (the nodes resume from ``state_dir``).
    """
    figures = profile is not None
    external = options.robot == "external"
    profile = profile if profile is not None else LoopProfile(time.monotonic())
    pending_oracle = oracle if callable(oracle) else None
    oracle_thread: threading.Thread | None = None
    summary = ExperimentSummary(scenario=dict(scenario.params), mode="ros",
                                iterations=list(done or []),
                                oracle=None if callable(oracle) else oracle)
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(options.domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_LOG_DIR", str(out_dir / "logs" / "ros"))
    env["PYTHONUNBUFFERED"] = "1"
    # Against an external robot there is no simulator of this machine to give a CPU of its own.
    speed = speedups.enable_runner(env, pin_cpus=options.pin_cpus and not external,
                                   learner_nice=options.learner_nice,
                                   helper_nice=options.helper_nice, profile=figures, echo=echo)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", env["ROS_AUTOMATIC_DISCOVERY_RANGE"])
    # Participants announce every 0.25 s and reliable writers send heartbeats every 0.1 s (not
    # 3 s): the node processes, created seconds after this process's participant, match it at
    # once, and a joint state lost on the way is sent again at once (ilc_ros_common.dds_discovery).
    own_profile = discovery_env(env, out_dir / "logs")
    if own_profile:  # for this process's participant too, created with the monitor node
        os.environ[PROFILES_ENV] = env[PROFILES_ENV]
    if TRANSPORT_ENV in env:  # the same transports as the nodes (kept: read at creation only)
        os.environ.setdefault(TRANSPORT_ENV, env[TRANSPORT_ENV])
    group = ProcessGroup(env, out_dir / "logs")
    # One init/signal/shutdown path with the node processes (ilc_ros_common.node_main): a
    # signal sets session.signal and the loop below sees it. The recorder spins on its own
    # executor thread (draining its backlog of joint states must not delay the monitor's view of
    # the experiment), so it is stopped and destroyed here, before the session closes.
    with speed, RosSession(domain_id=options.domain_id, context=rclpy.Context()) as session:
        recorded_figures = None
        if external:
            p = scenario.params
            recorded_figures = RecordedRunFigures(
                scenario.robot.joint_names, scenario.robot.limits.effort, controller_period(p),
                p.get("robot.effort_scale", [1.0]), float(p.get("learner.buffer_seconds", 120.0)))
        monitor = session.add(Monitor(profile, figures, recorded_figures,
                                      context=session.context))
        if own_profile:  # read when the participant was created: the environment is restored
            os.environ.pop(PROFILES_ENV, None)
        recorder = None
        rec_executor = rec_thread = None
        recorded = False  # the last run is in the recorder: it stops before the nodes
        try:
            # Nothing is published before its consumers are matched (DDS discovery between two
            # processes can take seconds): the simulator's clock starts once the learner (and
            # the recorder) listen to joint_states, the planner publishes its first reference
            # once the simulator, the learner (and the recorder) subscribe to it, named in
            # planner.wait_for_nodes. The planner plans the iteration limit and no more, so no
            # run starts while the runner stops the nodes.
            live = options.foxglove_port is not None
            n_rec = (1 if options.record else 0) + live
            nodes, robot_clock = NODES, True
            if external:
                # Nothing moves before the robot is there and the user agreed (or --yes).
                robot_clock = wait_for_robot(session, monitor, options.robot_timeout_s, echo)
                ask_once(first_motion_preview(scenario, recorded_figures.latest_position()),
                         scenario.robot.limits, yes=options.yes)
                nodes = EXTERNAL_NODES
            # The planner gates on the nodes started here; the robot's controller is counted
            # among the reference's subscribers (the simulator's, or the external robot's).
            gate = ",".join((["ilc_learner"] if external else ["robot_sim", "ilc_learner"])
                            + ([RECORDER_NODE] if options.record else [])
                            + ([FOXGLOVE_NODE] if live else []))
            states = state_dir(out_dir)
            extra = {"robot_sim": ["-p", f"sim.realtime_factor:={float(options.realtime_factor)}",
                                   "-p", f"sim.wait_for_subscribers:={1 + n_rec}",
                                   "-p", f"sim.state_file:={states / 'robot_sim.state'}"],
                     "ilc_learner": ["-p",
                                     f"learner.state_file:={states / 'ilc_learner.state'}"],
                     # the learner, the robot (and the recorder); against an external robot
                     # also this monitor, so that the robot's controller is among them
                     "topt_planner": ["-p", "planner.wait_for_subscribers:="
                                      f"{(3 if external else 2) + n_rec}",
                                      "-p", f"planner.wait_for_nodes:={gate}",
                                      "-p", f"planner.retry_timeout:={options.retry_timeout_s}",
                                      "-p", f"planner.state_file:={states / 'topt_planner.state'}",
                                      "-p", f"planner.max_iterations:={int(rule.max_iterations)}"]}
            if external:
                for k, v in EXTERNAL_DEFAULTS.items():
                    value = scenario.params.get(k, v)
                    extra["topt_planner"] += ["-p", f"{k}:={str(value).lower()}"]
            elif options.realtime_factor <= 0.0:
                delay = max(float(scenario.params.get("planner.start_delay", 0.0)),
                            UNPACED_START_DELAY_S)
                extra["topt_planner"] += ["-p", f"planner.start_delay:={delay}"]
            # A fresh experiment has no correction held anywhere (nothing learned, no state
            # files): the planner's first start skips its wait for one (planner.recovery_wait,
            # 1 s of the start-up); a respawned planner waits as configured.
            fresh = not done and not (states.is_dir() and any(states.iterdir()))
            first_only = {"topt_planner": ["-p", "planner.recovery_wait:=0.0"]} if fresh else {}
            for name, module, sim_time in nodes:
                if external and name == "topt_planner":
                    # The robot does not wait for the learner (a simulator started here does):
                    # no motion before the learner takes its joint states.
                    learner_listens(session, monitor, options.robot_timeout_s, echo)
                group.start(name, node_argv(module, scenario.file, sim_time and robot_clock,
                                            extra.get(name, []),
                                            speed.nice(name)),
                            first_only.get(name, ()))
                echo(f"started {name} (pid {group.children[-1].proc.pid})")
            if options.foxglove_port is not None:
                port = int(options.foxglove_port)
                group.start(FOXGLOVE_NODE, node_argv(
                    "ilc_foxglove.foxglove_node", scenario.file, False,
                    ["-p", f"foxglove.port:={port}"], options.helper_nice))
                echo(f"started {FOXGLOVE_NODE} (pid {group.children[-1].proc.pid}): open "
                     f"ws://localhost:{port} in Foxglove")
            if options.record:
                from ilc_experiment.bag_report import recording_metadata

                # The recorder starts at once, so that discovery runs meanwhile; the oracle goes
                # into its metadata afterwards (the record is written when a file
                # is finished).
                recorder = RunRecorder(out_dir / "bags", scenario=scenario.name,
                                       revision=revision(),
                                       metadata=recording_metadata(summary.scenario, None, rule),
                                       robot=scenario.robot, node_name=RECORDER_NODE,
                                       context=session.context)
                if pending_oracle is not None:
                    # The oracle is computed later: runs that end before it keep their files
                    # open, so that its figures reach every recording.
                    recorder.hold_files()
                rec_executor = SingleThreadedExecutor(context=session.context)
                rec_executor.add_node(recorder)
                rec_thread = threading.Thread(target=_spin, args=(rec_executor,), daemon=True,
                                              name="recorder")
                rec_thread.start()
            # The recorder's and DDS's threads yield to the nodes (the oracle's lowers itself).
            speed.lower_helpers()

            def oracle_into_recordings() -> None:
                """The known oracle into the metadata of the recordings not finished yet."""
                if recorder is not None and summary.oracle is not None:
                    recorder.update_metadata(recording_metadata(summary.scenario,
                                                                summary.oracle, rule))

            def take_oracle(compute: Callable[[], OracleRecord | None]) -> None:
                """Compute the oracle and put it into the recordings' metadata (on a thread:
                the monitor's view of the experiment must not wait for it)."""
                speed.lower_this_thread()
                t0 = time.monotonic()
                try:
                    summary.oracle = compute()
                    profile.oracle_s = time.monotonic() - t0
                    oracle_into_recordings()
                finally:
                    if recorder is not None:  # held for the oracle until now
                        recorder.release_files()

            oracle_into_recordings()  # an oracle given as a record
            last_progress = time.monotonic()
            lost_seen = 0  # lines of monitor.collector.lost already in summary.faults
            js_problems_seen = 0  # lines of monitor.joint_state_problems already in faults
            while True:
                session.spin_once()
                speed.place({c.name: c.proc.pid for c in group.children if c.proc is not None},
                            len(profile.references), profile.run_going)
                if pending_oracle is not None and profile.references:
                    # The first reference is out (the nodes have started): the oracle runs
                    # beside the experiment from now on.
                    oracle_thread = threading.Thread(target=take_oracle, args=(pending_oracle,),
                                                     daemon=True, name="oracle")
                    oracle_thread.start()
                    pending_oracle = None
                col = monitor.collector
                if external:
                    monitor.due_figures(time.monotonic())
                    for line in monitor.joint_state_problems[js_problems_seen:]:
                        summary.faults.append(f"joint_states: {line}")
                        echo(f"fault: joint_states: {line}")
                    js_problems_seen = len(monitor.joint_state_problems)
                for refusal in col.refusals[len(summary.refusals):]:
                    summary.refusals.append(refusal)
                for rec in col.pop_completed():
                    summary.iterations.append(rec)
                    echo(progress_line(rec, summary.oracle))
                    last_progress = time.monotonic()
                summary.iterations.sort(key=lambda r: r.iteration)  # a lost report's, late
                for line in col.lost[lost_seen:]:
                    summary.faults.append(line)
                    echo(f"fault: {line}")
                lost_seen = len(col.lost)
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
                    summary.stop = StopDecision(StopKind.ERROR_REPORTED,
                                                "error reported: " + "; ".join(fatal))
                    echo(summary.stop_reason)
                    break
                summary.stop = rule.should_stop(summary.iterations)
                if summary.stop is not None:
                    if recorder is not None and summary.iterations:
                        last = summary.iterations[-1].iteration
                        sim_report = profile.reports.get((SIM, last), (0.0, {}))[1]
                        end = float(sim_report.get(END_TIME_KEY, "nan"))
                        if external:
                            end = recorded_figures.run_end(last) or float("nan")
                        recorded = finish_recording(session, recorder, last, end)
                        if external:  # the runner's own figures of it, published just now
                            session.spin_until(lambda: False, RECORD_OWN_STATUS_S)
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
                    why = f"node {name} died (exit code {code})"
                    if options.respawn:
                        why += f" after {options.max_respawns} respawns"
                    summary.stop = StopDecision(StopKind.NODE_DIED, why)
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
            profile.peak_rss_mb.update(group.peak_rss_mb())
            if recorded:
                # The last run is recorded whole: stop taking messages before the nodes stop, so
                # that their idle samples after it are not recorded (and the stop does not wait).
                rec_executor.shutdown()
                rec_thread.join(timeout=5)
            codes = group.stop()
            bad = {k: v for k, v in codes.items() if v not in (0, -2, -15)}
            if bad:
                echo(f"node exit codes: {codes}")
            if oracle_thread is not None:  # into the metadata of the files still open
                oracle_thread.join()
            if rec_thread is not None:
                if not recorded:
                    time.sleep(0.3)  # let the recorder take the last messages
                    rec_executor.shutdown()
                    rec_thread.join(timeout=5)
                recorder.stop()
                recorder.destroy_node()
            profile.peak_rss_mb["runner"] = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                                             / 1024)
    if pending_oracle is not None:  # no reference came
        summary.oracle = pending_oracle()
    return summary
