"""Topic names (relative, remappable) and QoS profiles of the ILC system (docs/architecture.md)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from ilc_interfaces.msg import ModelCorrection
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

TRAJECTORY_TOPIC = "joint_trajectory_controller/joint_trajectory"
JOINT_STATES_TOPIC = "joint_states"
#: One learning step (``ilc_interfaces/msg/ModelCorrection``: iteration, alpha(s) and, in hybrid
#: mode, the identified parameters; ``ilc_ros_common.correction_msg``).
CORRECTION_TOPIC = "ilc/model_correction"
CORRECTION_TYPE = "ilc_interfaces/msg/ModelCorrection"
DIAGNOSTICS_TOPIC = "/diagnostics"
CLOCK_TOPIC = "/clock"

#: Reference trajectory: a late joiner still gets the last one.
TRAJECTORY_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Model correction, one message per learning step: like the reference. Reliable (the planner
#: waits for the step of an iteration before it re-plans, so a lost one would stall the loop) and
#: transient local, depth 1 (a planner or recorder that joins late gets the latest).
CORRECTION_QOS = TRAJECTORY_QOS
#: Joint states at 1 kHz: reliable with a deep queue, so no sample of a run is dropped.
JOINT_STATES_QOS = QoSProfile(depth=20000, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
#: Diagnostics: reliable; transient local so that a report published before a monitor was
#: discovered (e.g. the planner's iteration 0) still reaches it. Volatile subscribers (plain
#: diagnostic tools) are compatible and just get no history.
DIAGNOSTICS_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: The learning loop's topics, as the recorder records them and the live view forwards them:
#: (topic, message class, QoS its publishers offer).
LOOP_TOPICS = (
    (TRAJECTORY_TOPIC, JointTrajectory, TRAJECTORY_QOS),
    (JOINT_STATES_TOPIC, JointState, JOINT_STATES_QOS),
    (CORRECTION_TOPIC, ModelCorrection, CORRECTION_QOS),
    (DIAGNOSTICS_TOPIC, DiagnosticArray, DIAGNOSTICS_QOS),
)
