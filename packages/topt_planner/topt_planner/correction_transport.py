"""How a learning step reaches the planner node: the correction topics and the state file.

Alpha (``ilc/model_correction``) and, in hybrid mode, the identified parameters of the same run
(``ilc/identified_parameters``) arrive as two ``Float64MultiArray`` messages;
:class:`CorrectionInput` decodes them and hands on one
:class:`~robot_path.model_correction.ModelCorrection` once both parts of a run are in. The state
file keeps alpha, and ``<file>.identified`` the identification.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ilc_ros_common.conversions import (
    correction_to_msg,
    msg_to_correction,
    msg_to_parametric,
    parametric_to_msg,
)
from ilc_ros_common.state_file import load_state, save_state
from ilc_ros_common.topics import (
    CORRECTION_QOS,
    CORRECTION_TOPIC,
    IDENTIFIED_QOS,
    IDENTIFIED_TOPIC,
)
from rclpy.node import Node
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection, ParametricError
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.robot_model import RobotModel
from std_msgs.msg import Float64MultiArray

from topt_planner.plan_checks import correction_problem
from topt_planner.planner_protocol import ProtocolSettings


def _identified_file(path: str | Path) -> Path:
    return Path(str(path) + ".identified")


def save(path: str | Path, corr: ModelCorrection) -> None:
    """Persist ``corr`` (the identification first); raises OSError."""
    if corr.identified is not None:
        save_state(_identified_file(path), parametric_to_msg(corr.identified))
    save_state(path, correction_to_msg(corr.alpha))


class CorrectionInput:
    """The node's correction subscriptions: ``deliver(ModelCorrection)`` once a run's parts are
    in, ``refuse(what, reason)`` for a message that does not decode."""

    def __init__(self, node: Node, robot: RobotModel, settings: ProtocolSettings,
                 deliver: Callable[[ModelCorrection], None],
                 refuse: Callable[[str, str], None]) -> None:
        self.robot = robot
        self.hybrid = settings.hybrid
        self.deliver, self.refuse = deliver, refuse
        #: hybrid mode: identified parameters by run, and alpha waiting for its identification
        self.identified: dict[int, ParametricCorrection] = {}
        self.waiting: PathCorrection | None = None
        self.subs = [node.create_subscription(Float64MultiArray, CORRECTION_TOPIC,
                                              self.on_alpha, CORRECTION_QOS)]
        if self.hybrid:
            self.subs.append(node.create_subscription(Float64MultiArray, IDENTIFIED_TOPIC,
                                                      self.on_identified, IDENTIFIED_QOS))

    def unmatched(self) -> list[str]:
        """Correction topics without a publisher (one that could hold a correction)."""
        return [s.topic_name for s in self.subs if s.get_publisher_count() == 0]

    def load(self, path: str) -> None:
        """Deliver the correction kept in the state file ``path``, if any ('' = none); raises
        StateFileError."""
        if not path:
            return
        ident = load_state(_identified_file(path), Float64MultiArray) if self.hybrid else None
        alpha = load_state(path, Float64MultiArray)
        if ident is not None:
            self.on_identified(ident)
        if alpha is not None:
            self.on_alpha(alpha)

    def on_alpha(self, msg: Float64MultiArray) -> None:
        try:
            alpha = msg_to_correction(msg)
        except CorrectionError as e:
            self.refuse("model correction", str(e))
            return
        problem = correction_problem(alpha, None, self.robot)  # before it joins its parameters
        if problem:
            self.refuse("model correction", problem)
        elif not self.hybrid:
            self.deliver(ModelCorrection(alpha))
        elif alpha.iteration in self.identified:
            self.deliver(ModelCorrection(alpha, self.identified[alpha.iteration]))
        else:
            self.waiting = alpha  # delivered when its identification arrives

    def on_identified(self, msg: Float64MultiArray) -> None:
        try:
            ident = msg_to_parametric(msg)
        except ParametricError as e:
            self.refuse("identified parameters", str(e))
            return
        problem = correction_problem(None, ident, self.robot)
        if problem:
            self.refuse("identified parameters", problem)
            return
        self.identified = {k: v for k, v in self.identified.items() if k >= ident.iteration - 1}
        self.identified[ident.iteration] = ident
        if self.waiting is not None and self.waiting.iteration == ident.iteration:
            alpha, self.waiting = self.waiting, None
            self.deliver(ModelCorrection(alpha, ident))
