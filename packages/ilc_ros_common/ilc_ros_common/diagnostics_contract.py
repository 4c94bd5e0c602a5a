"""What the nodes report on ``/diagnostics`` (:data:`ilc_ros_common.topics.DIAGNOSTICS_TOPIC`):
status names and the value keys readers rely on, defined once.

Each node publishes one ``diagnostic_msgs/DiagnosticStatus`` per iteration under its status
name, level OK with the figures below, or level ERROR with the reason as message. Every status
of an iteration carries :data:`ITERATION_KEY` (an integer), which the runner's collector and the
recorder's routing key on. Nodes may add further values; these are the ones read back.
"""

from __future__ import annotations

#: Value key of the iteration (run) a status belongs to (integer as text).
ITERATION_KEY = "iteration"

#: The planner's report after planning iteration k (with alpha_(k-1)).
PLANNER_STATUS = "topt_planner: plan"
#: The simulator's report after executing run k.
SIM_STATUS = "robot_sim: run"
#: The simulator's report after executing an approach move (before run k; never a run).
APPROACH_STATUS = "robot_sim: approach"
#: The learner's report after learning alpha_k from run k.
LEARNER_STATUS = "ilc_learner: correction"

DURATION_KEY = "duration_s"  #: planned motion duration, s
PLAN_TIME_KEY = "plan_time_s"  #: wall time of planning, s
RMS_ERROR_KEY = "rms_tracking_error_rad"  #: RMS tracking error over joints and samples, rad
MAX_ERROR_KEY = "max_tracking_error_rad"  #: largest tracking error, rad
TORQUE_RATIO_KEY = "max_torque_ratio"  #: max commanded torque / limit (before saturation)
SATURATED_KEY = "saturated_fraction"  #: fraction of samples with any joint saturated
DTAU_NORM_KEY = "dtau_norm"  #: RMS of the measured torque mismatch on the path grid, N m
ALPHA_NORM_KEY = "alpha_norm"  #: RMS of the learned alpha on the path grid, N m
SAMPLES_KEY = "samples"  #: samples of the executed run (simulator)
RETRY_KEY = "retry"  #: planner, level WARN: how often this iteration's reference was repeated
START_TIME_KEY = "start_time_s"  #: sim time the run started at, s (simulator)
END_TIME_KEY = "end_time_s"  #: sim time of the run's last sample, s (simulator)

#: The figures each status carries at level OK (besides :data:`ITERATION_KEY`).
STATUS_FIGURES: dict[str, tuple[str, ...]] = {
    PLANNER_STATUS: (DURATION_KEY, PLAN_TIME_KEY),
    SIM_STATUS: (RMS_ERROR_KEY, MAX_ERROR_KEY, TORQUE_RATIO_KEY, SATURATED_KEY),
    LEARNER_STATUS: (DTAU_NORM_KEY, ALPHA_NORM_KEY),
}
