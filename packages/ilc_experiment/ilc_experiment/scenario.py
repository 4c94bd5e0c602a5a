"""Scenarios: a ROS 2 params file naming robot, true-plant mismatch, path, gains, noise, grid and
the learning weights. The same file drives the offline mode and the three nodes
(``--ros-args --params-file``). Shipped scenarios live in ``ilc_bringup/config/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robot_path.description import body_names, chain_tip
from robot_path.gains import GainReport
from robot_path.input_errors import closest_name
from robot_path.params import (
    ParamsError,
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
    near = closest_name(Path(name_or_path).stem, shipped)
    hint = f" (did you mean '{near}'?)" if near else ""
    raise ParamsError(f"scenario '{name_or_path}' is neither a file nor a shipped scenario "
                      f"{shipped}{hint}")


#: Parameters every ROS node has; a scenario may set them.
ROS_PARAMS = ("use_sim_time",)


def known_parameter_names() -> tuple[str, ...]:
    """Every parameter a node or the runner declares (the nodes' spec lists)."""
    from ilc_learner.learner_node import NODE_PARAMS as LEARNER_NODE_PARAMS
    from ilc_learner.learner_params import LEARNER_PARAMS
    from robot_path.parametric import MODE_PARAMS
    from robot_path.params import ROBOT_PATH_PARAMS
    from robot_sim.sim_node import NODE_PARAMS as SIM_NODE_PARAMS
    from robot_sim.sim_params import SIM_PARAMS
    from topt_planner.iteration_planner import SAFE_START_PARAMS
    from topt_planner.planner_node import NODE_PARAMS as PLANNER_NODE_PARAMS
    from topt_planner.planner_params import PLANNER_PARAMS

    specs = (*ROBOT_PATH_PARAMS, *PLANNER_PARAMS, *PLANNER_NODE_PARAMS, *SIM_PARAMS,
             *SIM_NODE_PARAMS, *LEARNER_PARAMS, *LEARNER_NODE_PARAMS, *MODE_PARAMS,
             *SAFE_START_PARAMS, *EXPERIMENT_PARAMS)
    return tuple(s.name for s in specs) + ROS_PARAMS


def check_parameter_names(params: dict[str, Any], source: str | Path) -> None:
    """Raise ParamsError for a parameter no node declares (ROS would ignore it silently),
    naming the closest known name."""
    known = known_parameter_names()
    for name in params:
        if name in known or name.startswith("qos_overrides."):
            continue
        near = closest_name(name, known)
        hint = f"; did you mean '{near}'?" if near else ""
        raise ParamsError(f"{source}: unknown parameter '{name}' (no node declares it, ROS "
                          f"would ignore it){hint}")


@dataclass
class Scenario:
    """A loaded scenario: flat parameters plus the nominal robot and the path; ``gains`` the
    controller gains (given or from the model) once :func:`preflight` has checked them."""

    file: Path
    params: dict[str, Any]
    robot: RobotModel
    path: JointPath
    gains: GainReport | None = field(default=None, repr=False)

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
    check_parameter_names(params, f)
    try:
        robot = robot_from_params(params)
        return Scenario(f, params, robot, path_from_params(params, robot))
    except ValueError as e:
        raise ParamsError(f"{f}: {e}") from None


def check_body(params: dict[str, Any], name: str, robot: RobotModel) -> str:
    """The body named by parameter ``name`` ('' or absent: the tip of the controlled chain);
    ParamsError unless the nominal model has it."""
    body = str(params.get(name) or "")
    if not isinstance(params.get(name, ""), str):
        raise ParamsError(f"parameter '{name}' must be a string, got {params[name]!r}")
    if not body:
        return chain_tip(robot.model)
    known = body_names(robot.model)
    if body not in known:
        near = closest_name(body, known)
        hint = f"; did you mean '{near}'?" if near else ""
        raise ParamsError(f"{name}: '{body}' is not a link of '{robot.name}' with the controlled "
                          f"joints (links: {list(known)}){hint}")
    return body


def preflight(scenario: Scenario) -> None:
    """Raise ParamsError unless the scenario can run, before any process, oracle or plan: the
    payload bodies are links of the model, the gains are stable at the controller rate (and
    set ``scenario.gains``), the plant builds (per-joint vectors, nominal/plant consistency),
    the sensing settings fit the controller rate, the learner and the planner accept their
    parameters and the nominal model finds a feasible time-optimal plan along the path."""
    from ilc_learner.learner_params import learner_from_params
    from robot_sim.sim_params import check_sensing, gain_report_from_params, plant_from_params
    from topt_planner.iteration_planner import safe_start_from_params
    from topt_planner.planner import TimeOptimalPlanner
    from topt_planner.planner_params import planner_settings_from_params

    p, f = scenario.params, scenario.file
    try:
        check_body(p, "plant.payload_body", scenario.robot)
        check_body(p, "learner.payload_body", scenario.robot)
        scenario.gains = gain_report_from_params(p, scenario.robot)
        plant = plant_from_params(p, scenario.robot)
        check_sensing(p, plant.dt, plant.dof)
        learner_from_params(p, scenario.robot, scenario.path)
        settings = planner_settings_from_params(p)
        safe_start_from_params(p)
        res = TimeOptimalPlanner(scenario.robot, scenario.path, settings).plan(None, sample=False)
    except ValueError as e:
        raise ParamsError(f"{f}: {e}") from None
    if not res.ok:
        raise ParamsError(f"{f}: path.waypoints: no feasible plan ({res.status}: {res.message})")
