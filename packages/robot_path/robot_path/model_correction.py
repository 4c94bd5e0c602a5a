"""One learning step: the correction alpha(s) learned from a run and, in hybrid mode, the
parameters identified after it.

This is what the learner publishes after each run and the planner plans with, as one unit: the
iteration, alpha and the identification can never be joined wrongly because they travel together
(``ilc/model_correction``, ``ilc_interfaces/msg/ModelCorrection``).
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_path.parametric import ParametricCorrection, ParametricError
from robot_path.path_correction import CorrectionError, PathCorrection


@dataclass(frozen=True)
class ModelCorrection:
    """alpha(s) (N m, on the path coordinate) and, in hybrid mode, the identified parameters.

    Attributes:
        alpha: the nonparametric correction; its ``iteration`` is the run it was learned from.
        identified: the identified payload, friction and armature (hybrid mode), or ``None``
            (alpha mode). When given it belongs to the same run and joints as ``alpha``.
    """

    alpha: PathCorrection
    identified: ParametricCorrection | None = None

    def __post_init__(self) -> None:
        ident = self.identified
        if ident is None:
            return
        if ident.iteration != self.alpha.iteration:
            raise ParametricError(f"identified parameters of run {ident.iteration} travel with "
                                  f"the correction of run {self.alpha.iteration}")
        if tuple(ident.joint_names) != tuple(self.alpha.joint_names):
            raise CorrectionError(f"identified parameters name joints {list(ident.joint_names)},"
                                  f" alpha {list(self.alpha.joint_names)}")

    @property
    def iteration(self) -> int:
        """The run (iteration) this step was learned from; -1 for none."""
        return self.alpha.iteration

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.alpha.joint_names)
