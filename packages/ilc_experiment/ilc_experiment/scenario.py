"""Scenarios: a ROS 2 params file naming robot, true-plant mismatch, path, gains, noise, grid and
the learning weights. The same file drives the offline mode and the three nodes
(``--ros-args --params-file``). Shipped scenarios live in ``ilc_bringup/config/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robot_path.params import (
    ParamSpec,
    get,
    load_params_file,
    path_from_params,
    robot_from_params,
    scenario_name,
)
from robot_path.path import JointPath
from robot_path.robot_model import RobotModel

from ilc_experiment.convergence import StopRule

DEFAULT_SCENARIO = "ur5e_payload.yaml"

EXPERIMENT_PARAMS = (
    ParamSpec("experiment.iterations", 5, "number of runs (iteration 0 plans with alpha = 0)"),
    ParamSpec("experiment.duration_tol", 0.0,
              "stop early when the relative duration change is below this (0: never)"),
    ParamSpec("experiment.alpha_tol", 0.0, "... and the relative change of |alpha| below this"),
)


def config_dir() -> Path:
    """Directory of the shipped scenario files: ``ilc_bringup/config`` in the source tree, else
    the installed ``share/ilc_bringup/config``."""
    here = Path(__file__).resolve().parents[2] / "ilc_bringup" / "config"
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("ilc_bringup")) / "config"


def resolve_scenario(name_or_path: str | None) -> Path:
    """Path of a scenario: a file path, or the name of a shipped one (with or without .yaml)."""
    if not name_or_path:
        return config_dir() / DEFAULT_SCENARIO
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    for cand in (config_dir() / name_or_path, config_dir() / f"{name_or_path}.yaml"):
        if cand.is_file():
            return cand
    shipped = sorted(x.stem for x in config_dir().glob("*.yaml"))
    raise FileNotFoundError(f"scenario '{name_or_path}' is neither a file nor a shipped scenario "
                            f"{shipped}")


@dataclass
class Scenario:
    """A loaded scenario: flat parameters plus the nominal robot and the path."""

    file: Path
    params: dict[str, Any]
    robot: RobotModel
    path: JointPath

    @property
    def name(self) -> str:
        return scenario_name(self.params)

    def stop_rule(self, iterations: int | None = None) -> StopRule:
        spec = {s.name: s for s in EXPERIMENT_PARAMS}
        k = iterations if iterations is not None else int(get(self.params,
                                                              spec["experiment.iterations"]))
        if k < 1:
            raise ValueError(f"iterations must be >= 1, got {k}")
        return StopRule(k, float(get(self.params, spec["experiment.duration_tol"])),
                        float(get(self.params, spec["experiment.alpha_tol"])))


def load_scenario(name_or_path: str | None = None) -> Scenario:
    """Load a scenario file (default: the shipped default scenario)."""
    f = resolve_scenario(name_or_path)
    params = load_params_file(f)
    robot = robot_from_params(params)
    return Scenario(f, params, robot, path_from_params(params, robot))
