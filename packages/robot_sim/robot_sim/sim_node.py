"""ROS 2 node ``robot_sim``: the MuJoCo true plant under a JTC-style joint controller.

The rules (runs at their start time, preemption, pacing, idle ticks, /clock, reports, the kept
sim time) are :class:`robot_sim.sim_protocol.SimProtocol`'s; this node reads the parameters,
turns messages into its events and carries out its actions.

* Subscribes ``joint_trajectory_controller/joint_trajectory`` (from transient-local and volatile
  publishers alike) and the model corrections: an untagged reference belongs to the iteration
  after the newest correction (:mod:`ilc_ros_common.run_identity`).
* Publishes ``joint_states`` (position rad, velocity rad/s, effort = measured torque in N m /
  ``robot.effort_scale``, in ``sim.joint_states_order`` with ``sim.extra_joints``, as a
  joint_state_broadcaster would: :mod:`robot_sim.sensing`,
  :mod:`robot_sim.joint_states_layout`), ``/clock`` (the simulation is the
  time source: run the other nodes with ``use_sim_time:=true``; this node ticks on the steady
  clock either way) and ``/diagnostics`` (``robot_sim: run``), through
  :class:`robot_sim.sim_output.SimOutput`.
* ``sim.state_file``: the sim time is kept there (a ``rosgraph_msgs/Clock``) and resumed from it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from ilc_interfaces.msg import ModelCorrection
from ilc_ros_common.conversions import seconds_to_time, time_to_seconds
from ilc_ros_common.node_main import run_node
from ilc_ros_common.parameters import declare_specs
from ilc_ros_common.protocol_actions import write_log
from ilc_ros_common.run_identity import reference_iteration, tagged_approach
from ilc_ros_common.speedups import profile as prof
from ilc_ros_common.state_file import StateFileError, load_state, save_state
from ilc_ros_common.topics import CORRECTION_QOS, CORRECTION_TOPIC
from ilc_ros_common.wire import IncomingReference, subscribe_references
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from robot_path.params import ROBOT_PATH_PARAMS, path_from_params, robot_from_params
from robot_path.reference import ReferenceError
from rosgraph_msgs.msg import Clock

from robot_sim.sim_actions import Action, Log, Persist, SetTimer
from robot_sim.sim_output import SimOutput
from robot_sim.sim_params import (
    SIM_PARAMS,
    check_sensing,
    initial_position,
    joint_states_layout,
    plant_from_params,
)
from robot_sim.sim_protocol import NODE_PARAMS, SimConfig, SimProtocol


class SimNode(Node):
    """The simulator node; ``node_kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``,
    ``parameter_overrides``), for running it in-process. Bad parameters raise ParamsError."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("robot_sim", **node_kwargs)
        params = declare_specs(self, ROBOT_PATH_PARAMS, SIM_PARAMS, NODE_PARAMS)
        robot = robot_from_params(params)
        path = path_from_params(params, robot)
        plant = plant_from_params(params, robot)
        sensing = check_sensing(params, plant.dt, robot.dof)
        config = SimConfig.from_params(params)
        self.state_file = Path(params["sim.state_file"]) if config.keeps_state else None
        self.protocol = SimProtocol(plant, config, sensing, initial_position(params, path),
                                    self._load_state(), joint_states_layout(params, robot))
        self.out = SimOutput(self, self.protocol.joint_state_names, robot.name,
                             self.protocol.max_run_samples)
        self.last_correction: int | None = None
        subscribe_references(self, self._on_trajectory)
        self.create_subscription(ModelCorrection, CORRECTION_TOPIC, self._on_correction,
                                 CORRECTION_QOS)
        # The simulator is the time source: its timer runs on the steady clock, so use_sim_time
        # (set for every node by the launch files) cannot stall it.
        self._timer = self.create_timer(self.protocol.timer_period_s, self._tick,
                                        clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"simulator ready: robot '{robot.name}' ({robot.dof} joints), controller "
            f"{1.0 / plant.dt:.0f} Hz, realtime factor {config.realtime_factor:g}")

    # -- events ------------------------------------------------------------------------------
    def _on_trajectory(self, incoming: IncomingReference) -> None:
        approach = tagged_approach(incoming.frame_id)  # an approach move leads to run <approach>
        iteration = approach if approach is not None else reference_iteration(
            incoming.frame_id, self.last_correction)
        accept = self.protocol.on_reference if approach is None else self.protocol.on_approach
        with prof.PROFILE.timed(prof.WALL_SETUP_KEY):  # the profile's figure (off: a no-op)
            try:
                reference, stamp = incoming.decode()
            except ReferenceError as e:
                actions = self.protocol.on_bad_reference(str(e), iteration)
            else:
                actions = accept(reference, stamp, iteration)
        self._apply(actions)

    def _on_correction(self, msg: ModelCorrection) -> None:
        """The iteration a correction was learned from (run identity of untagged references)."""
        k = int(msg.iteration)
        self.last_correction = k if self.last_correction is None else max(k, self.last_correction)

    def _tick(self) -> None:
        proto = self.protocol
        subscribers = 0 if proto.clock_started else self.out.subscribers
        # profile (off: no-ops): a run's ticks step and publish it, a waiting reference's set it up
        running = proto.running
        step = prof.WALL_STEP_KEY if running else prof.WALL_SETUP_KEY if proto.pending else None
        with prof.PROFILE.timed(step):
            actions = proto.on_tick(time.monotonic(), subscribers)
        if proto.running and not running:
            prof.PROFILE.begin(prof.WALL_RUN_KEY)  # the run's span, up to its report
        with prof.PROFILE.timed(prof.WALL_PUBLISH_KEY if running else None):
            self._apply(actions)

    # -- actions -----------------------------------------------------------------------------
    def _apply(self, actions: list[Action]) -> None:
        self.out.publish(actions)  # joint states, /clock and reports, in order
        for action in actions:
            if isinstance(action, Log):
                write_log(self.get_logger(), action)
            elif isinstance(action, Persist):
                self._save_state(action.sim_time)
            elif isinstance(action, SetTimer):
                self._timer.timer_period_ns = round(action.period_s * 1e9)
                self._timer.reset()

    def _load_state(self) -> float:
        """Simulated time to start from, s (``sim.state_file``, else 0)."""
        if self.state_file is None:
            return 0.0
        try:
            msg = load_state(self.state_file, Clock)
        except StateFileError as e:
            self.get_logger().error(f"ignoring sim.state_file: {e}")
            return 0.0
        if msg is None:
            return 0.0
        t = time_to_seconds(msg.clock)
        self.get_logger().info(f"resuming the clock at {t:.3f} s ({self.state_file})")
        return t

    def _save_state(self, sim_time: float) -> None:
        try:
            save_state(self.state_file, Clock(clock=seconds_to_time(sim_time)))
        except OSError as e:
            self.get_logger().error(f"cannot write sim.state_file {self.state_file}: {e}")

    def destroy_node(self) -> None:
        self.out.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(SimNode, args, events_executor=True))


if __name__ == "__main__":
    main()
