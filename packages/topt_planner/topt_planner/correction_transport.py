"""How a learning step reaches the planner node: ``ilc/model_correction`` and the state file.

One ``ilc_interfaces/msg/ModelCorrection`` per learning step (:mod:`ilc_ros_common.correction_msg`)
becomes one :class:`~robot_path.model_correction.ModelCorrection` for the protocol; the state
file keeps the message of the step the planner last planned from, identification included, as
its entry ``correction`` (:mod:`ilc_ros_common.state_file`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.state_file import CORRECTION_ENTRY, StateFileError, load_states, save_states
from ilc_ros_common.topics import CORRECTION_QOS, CORRECTION_TOPIC
from rclpy.node import Node
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricError
from robot_path.path_correction import CorrectionError


def save(path: str | Path, corr: ModelCorrection) -> None:
    """Persist ``corr`` in ``path`` ('': nowhere); raises OSError."""
    if str(path):
        save_states(path, {CORRECTION_ENTRY: model_correction_to_msg(corr)})


def load(path: str | Path) -> ModelCorrection | None:
    """The step kept in ``path`` (None: no file, or ``path`` ''); raises StateFileError."""
    found = load_states(path, {CORRECTION_ENTRY: ModelCorrectionMsg}) if str(path) else None
    msg = (found or {}).get(CORRECTION_ENTRY)
    if msg is None:
        return None
    try:
        return msg_to_model_correction(msg)
    except (CorrectionError, ParametricError) as e:
        raise StateFileError(f"{path}: {e}") from None


def subscribe(node: Node, deliver: Callable[[ModelCorrection], None],
              refuse: Callable[[str, str], None]):
    """The subscription that hands each decoded step to ``deliver`` (``refuse(what, reason)``
    for a message that does not decode)."""
    def on_msg(msg) -> None:
        try:
            corr = msg_to_model_correction(msg)
        except (CorrectionError, ParametricError) as e:
            refuse("model correction", str(e))
            return
        deliver(corr)
    return node.create_subscription(ModelCorrectionMsg, CORRECTION_TOPIC, on_msg, CORRECTION_QOS)
