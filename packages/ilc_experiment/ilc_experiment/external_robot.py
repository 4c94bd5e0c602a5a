"""What the runner needs to know before it commands a robot it does not simulate.

* :func:`first_motion_preview`: the first motion from the measured position: the approach move
  to the path start (:func:`robot_path.approach.plan_approach`, ``planner.approach_scale`` of the
  limits, as the planner plans it) followed by iteration 0's plan on the nominal model (safe
  start applied), for :func:`ilc_experiment.motion_consent.ask_once`.
* :func:`robot_ready`: whether the ROS graph holds a robot: a ``joint_states`` publisher and a
  subscriber on the trajectory topic that is not one of the runner's own nodes.
* :func:`external_defaults`: the parameters external mode sets unless the scenario sets them
  (``experiment.safe_start: true``).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from robot_path.approach import ApproachError, plan_approach
from robot_path.params import controller_period

from ilc_experiment.motion_consent import MotionPreview
from ilc_experiment.scenario import Scenario

#: ``planner.approach_scale`` when the scenario does not give it (the planner's default).
APPROACH_SCALE = 0.8

#: What external mode sets unless the scenario says otherwise.
EXTERNAL_DEFAULTS = {"experiment.safe_start": True}


class NoRobotError(RuntimeError):
    """No robot appeared on the ROS graph in time (the message says what is missing)."""


def external_defaults(params: dict) -> dict:
    """The :data:`EXTERNAL_DEFAULTS` the scenario ``params`` does not set."""
    return {k: v for k, v in EXTERNAL_DEFAULTS.items() if k not in params}


def first_motion_preview(scenario: Scenario, q_measured: np.ndarray) -> MotionPreview:
    """The approach from ``q_measured`` (rad, model order) to the path start, then run 0, as
    one :class:`MotionPreview` (positions rad, velocities rad/s, torques N m). Raises
    ``ValueError`` (``ApproachError`` naming the joint) when no approach or plan exists."""
    from topt_planner.iteration_planner import IterationPlanner, safe_start_from_params
    from topt_planner.planner_params import planner_settings_from_params

    p, robot = scenario.params, scenario.robot
    q_start = scenario.path.q(np.zeros(1))[0]
    scale = float(p.get("planner.approach_scale", APPROACH_SCALE))
    move = plan_approach(robot, np.asarray(q_measured, float), q_start, controller_period(p),
                         scale)
    planner = IterationPlanner(robot, scenario.path, planner_settings_from_params(p),
                               safe_start_from_params(p))
    plan = planner.plan(0, None)
    if not plan.ok:
        raise ApproachError(f"iteration 0: planning {plan.status}: {plan.message}")
    a, r = move.samples, plan.trajectory
    parts = [(a.q, a.qd, a.effort), (r.q, r.qd, r.effort)]
    q, qd, tau = (np.concatenate([x[i] for x in parts]) for i in range(3))
    return MotionPreview(robot.joint_names, q, qd, tau, move.duration + plan.duration,
                         f"approach to the path start ({move.duration:.2f} s), then run 0 "
                         f"({plan.duration:.2f} s)")


def robot_ready(joint_states_publishers: Iterable[str], trajectory_subscribers: Iterable[str],
                own_nodes: Iterable[str]) -> tuple[bool, str]:
    """``(ready, what is missing)`` from the node names publishing ``joint_states`` and
    subscribing the trajectory topic; ``own_nodes`` (the runner's) do not count."""
    own = set(own_nodes)
    missing = []
    if not [n for n in joint_states_publishers if n not in own]:
        missing.append("a joint_states publisher")
    if not [n for n in trajectory_subscribers if n not in own]:
        missing.append("a subscriber on the trajectory topic (the robot's controller)")
    return not missing, " and ".join(missing)
