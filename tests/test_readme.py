"""README stays true to the code: every declared parameter and console script is documented."""

from __future__ import annotations

import re
from pathlib import Path

from ilc_experiment.scenario import EXPERIMENT_PARAMS
from ilc_learner.learner_node import NODE_PARAMS as LEARNER_NODE_PARAMS
from ilc_learner.learner_params import LEARNER_PARAMS
from robot_path.params import ROBOT_PATH_PARAMS
from robot_sim.sim_node import NODE_PARAMS as SIM_NODE_PARAMS
from robot_sim.sim_params import SIM_PARAMS
from topt_planner.iteration_planner import SAFE_START_PARAMS
from topt_planner.planner_node import NODE_PARAMS as PLANNER_NODE_PARAMS
from topt_planner.planner_params import PLANNER_PARAMS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_every_declared_parameter_is_documented():
    specs = (*ROBOT_PATH_PARAMS, *PLANNER_PARAMS, *PLANNER_NODE_PARAMS, *SIM_PARAMS,
             *SIM_NODE_PARAMS, *LEARNER_PARAMS, *LEARNER_NODE_PARAMS, *EXPERIMENT_PARAMS,
             *SAFE_START_PARAMS)
    missing = [s.name for s in specs if f"`{s.name}`" not in README]
    assert not missing, f"README.md lacks parameters {missing}"


def test_every_console_script_is_documented():
    names = []
    for setup in sorted((ROOT / "packages").glob("*/setup.py")):
        names += re.findall(r'"([\w-]+) = [\w.]+:main"', setup.read_text())
    assert len(names) >= 6
    missing = [n for n in names if n not in README]
    assert not missing, f"README.md lacks console scripts {missing}"


def test_the_two_fresh_machine_commands():
    assert "make demo" in README and "make test" in README
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in ci
