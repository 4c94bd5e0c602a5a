"""Learner parameters (``learner.*``) and the learner and protocol they describe."""

from __future__ import annotations

from typing import Any

from robot_path.description import chain_tip
from robot_path.parametric import LEARNER_MODES, MODE_PARAMS
from robot_path.params import (
    ROBOT_PATH_PARAMS,
    ParamsError,
    ParamSpec,
    controller_period,
    get,
)
from robot_path.path import JointPath
from robot_path.robot_model import RobotModel

from ilc_learner.correction import CorrectionWeights
from ilc_learner.identification import ParametricIdentifier
from ilc_learner.learner import OBJECTIVES, ModelCorrectionLearner
from ilc_learner.learner_protocol import LearnerProtocol

LEARNER_PARAMS = (
    ParamSpec("learner.gamma1", 0.0, "g1: shrinkage of alpha toward 0 (dimensionless)"),
    ParamSpec("learner.gamma2", 0.0, "g2: tie of alpha to the previous alpha (dimensionless)"),
    ParamSpec("learner.gamma3", 10.0, "g3: smoothness of alpha along the path (dimensionless)"),
    ParamSpec("learner.cutoff_hz", 20.0, "zero-phase low-pass cutoff for differentiating q, Hz"),
    ParamSpec("learner.grid_samples", 201, "path samples M of alpha"),
    ParamSpec("learner.objective", "squared",
              "correction objective: squared (squared norms, closed form) or paper (eq. 7's "
              "plain norms, SOCP)"),
    ParamSpec("learner.max_gap", 0.0,
              "longest joint_states gap bridged by interpolation, s (0: none beyond 1.5 periods)"),
    ParamSpec("learner.period_tolerance", 0.01,
              "step deviation (fraction of the period) up to which a run is taken as uniform"),
    ParamSpec("learner.torque_delay", 0.0,
              "known lag of the measured effort behind the applied torque, s (compensated)"),
    *MODE_PARAMS,
    ParamSpec("learner.id_regularization", 1e-4,
              "hybrid: ridge weight of the identification, relative to mean(diag(A'A))"),
)

#: The node parameters of the run protocol (:class:`~ilc_learner.learner_protocol.LearnerProtocol`).
NODE_PARAMS = (
    ParamSpec("learner.run_timeout", 10.0,
              "wall time after a run's expected end before it is refused as incomplete, s"),
    ParamSpec("learner.buffer_seconds", 120.0, "joint-state history kept, s of samples"),
    ParamSpec("learner.post_roll", 0.2,
              "joint states after the reference end used for filtering, s (cut at a gap)"),
    ParamSpec("learner.state_file", "",
              "file the last correction is kept in and resumed from ('' = none)"),
    ParamSpec("learner.max_tracking_error", 0.0,
              "a run whose measured motion lags the reference by more, or ends further from its "
              "end, is refused, rad (0: no lag test; never leaving the start always refuses)"),
)


def learner_mode(params: dict[str, Any]) -> str:
    """``learner.mode``, checked."""
    spec = {s.name: s for s in LEARNER_PARAMS}
    mode = str(get(params, spec["learner.mode"]))
    if mode not in LEARNER_MODES:
        raise ParamsError(f"learner.mode must be one of {list(LEARNER_MODES)}, got '{mode}'")
    return mode


def learner_from_params(params: dict[str, Any], robot: RobotModel, path: JointPath
                        ) -> ModelCorrectionLearner:
    """Learner with the nominal ``robot`` model along ``path``."""
    spec = {s.name: s for s in LEARNER_PARAMS}
    weights = CorrectionWeights(float(get(params, spec["learner.gamma1"])),
                                float(get(params, spec["learner.gamma2"])),
                                float(get(params, spec["learner.gamma3"])))
    objective = get(params, spec["learner.objective"])
    if objective not in OBJECTIVES:
        raise ParamsError(f"parameter 'learner.objective' must be one of {', '.join(OBJECTIVES)}"
                          f", got {objective!r}")
    identifier = None
    if learner_mode(params) == "hybrid":
        try:
            identifier = ParametricIdentifier(
                robot, str(get(params, spec["learner.payload_body"])) or chain_tip(robot.model),
                float(get(params, spec["learner.id_regularization"])))
        except ValueError as e:
            raise ParamsError(f"learner.mode hybrid: {e}") from None
    return ModelCorrectionLearner(robot, path, weights,
                                  cutoff_hz=float(get(params, spec["learner.cutoff_hz"])),
                                  grid_samples=int(get(params, spec["learner.grid_samples"])),
                                  objective=objective,
                                  period_tolerance=float(get(params,
                                                             spec["learner.period_tolerance"])),
                                  max_gap=float(get(params, spec["learner.max_gap"])),
                                  torque_delay=float(get(params, spec["learner.torque_delay"])),
                                  identifier=identifier)


def protocol_from_params(params: dict[str, Any], learner: ModelCorrectionLearner
                         ) -> LearnerProtocol:
    """The run protocol around ``learner`` (:data:`NODE_PARAMS`, the controller period,
    ``robot.effort_scale``)."""
    spec = {s.name: s for s in (*NODE_PARAMS, *ROBOT_PATH_PARAMS)}
    return LearnerProtocol(learner, controller_period(params),
                           run_timeout=float(get(params, spec["learner.run_timeout"])),
                           buffer_seconds=float(get(params, spec["learner.buffer_seconds"])),
                           post_roll=float(get(params, spec["learner.post_roll"])),
                           max_tracking_error=float(get(params,
                                                        spec["learner.max_tracking_error"])),
                           effort_scale=get(params, spec["robot.effort_scale"]))
