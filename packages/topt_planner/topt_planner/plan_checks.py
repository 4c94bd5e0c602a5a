"""The planner's own checks: of a correction before it plans with it, of a plan before it goes out.

A correction is planned with only when it is for the robot's joints, finite and within the
effort limits (|alpha| <= the datasheet torque limit of its joint, N m): a learner gone wrong
must not steer the plan. A planned reference goes out only when it meets the controller
contract on the model it was planned with (:func:`robot_path.reference.validate_reference`:
its joints, finite values, increasing times, at rest at the end, positions inside the limits).
Its feed-forward torque is not bounded here: between the planner's grid points it may exceed
the planned limit by a few per cent (alpha varies between them), which the plant's saturation
and the learner handle.
"""

from __future__ import annotations

import numpy as np
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference, ReferenceError, validate_reference
from robot_path.robot_model import RobotModel
from robot_path.time_law import SampledTrajectory


def correction_problem(alpha: PathCorrection | None, identified: ParametricCorrection | None,
                       robot: RobotModel) -> str:
    """'' if ``alpha`` and ``identified`` may be planned with for ``robot``, else why not."""
    names = robot.joint_names
    for what, part in (("alpha", alpha), ("identified parameters", identified)):
        if part is not None and tuple(part.joint_names) != tuple(names):
            return f"{what} joints {list(part.joint_names)} do not match the robot's {list(names)}"
    if alpha is not None:
        a = np.asarray(alpha.alpha, float)
        if not (np.isfinite(a).all() and np.isfinite(alpha.s).all()):
            k, j = np.argwhere(~np.isfinite(a))[0] if not np.isfinite(a).all() else (0, 0)
            return f"alpha of joint '{names[j]}' at path sample {k} is not finite"
        over = np.abs(a) / robot.limits.effort
        if (over > 1.0).any():
            k, j = np.unravel_index(np.argmax(over), over.shape)
            return (f"|alpha| of joint '{names[j]}' at s = {alpha.s[k]:.4f} is {abs(a[k, j]):.4g}"
                    f" N m, above its effort limit {robot.limits.effort[j]:.4g} N m")
    if identified is not None and not np.isfinite(identified.vector()).all():
        return "identified parameters are not finite"
    return ""


def model_correction_problem(corr: ModelCorrection, robot: RobotModel) -> str:
    """:func:`correction_problem` of one learning step."""
    return correction_problem(corr.alpha, corr.identified, robot)


def reference_problem(trajectory: SampledTrajectory, robot: RobotModel) -> str:
    """'' if the planned ``trajectory`` may be published for ``robot`` (the model it was planned
    with), else why not."""
    try:
        validate_reference(JointReference.from_samples(robot.joint_names, trajectory),
                           robot.joint_names, robot.limits)
    except ReferenceError as e:
        return str(e)
    return ""
