"""README and docs stay true to the code: every declared parameter is in docs/parameters.md,
every console script in docs/usage.md, and README gives the two fresh-machine commands."""

from __future__ import annotations

import re
from pathlib import Path

from ilc_experiment.scenario import EXPERIMENT_PARAMS
from ilc_foxglove.foxglove_node import FOXGLOVE_PARAMS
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
PARAMETERS = (ROOT / "docs" / "parameters.md").read_text()
USAGE = (ROOT / "docs" / "usage.md").read_text()


SPECS = (*ROBOT_PATH_PARAMS, *PLANNER_PARAMS, *PLANNER_NODE_PARAMS, *SIM_PARAMS,
         *SIM_NODE_PARAMS, *LEARNER_PARAMS, *LEARNER_NODE_PARAMS, *EXPERIMENT_PARAMS,
         *SAFE_START_PARAMS, *FOXGLOVE_PARAMS)


def test_every_declared_parameter_is_documented():
    assert len(SPECS) >= 40
    missing = [s.name for s in SPECS if f"| `{s.name}` |" not in PARAMETERS]
    assert not missing, f"docs/parameters.md lacks parameters {missing}"


def test_the_parameter_table_lists_only_declared_parameters():
    rows = re.findall(r"^\| `([\w.]+)` \|", PARAMETERS, flags=re.MULTILINE)
    assert len(rows) == len(set(rows)), "docs/parameters.md lists a parameter twice"
    stale = sorted(set(rows) - {s.name for s in SPECS})
    assert not stale, f"docs/parameters.md lists parameters no code declares: {stale}"


def test_every_console_script_is_documented():
    names = []
    for setup in sorted((ROOT / "packages").glob("*/setup.py")):
        names += re.findall(r'"([\w-]+) = [\w.]+:main"', setup.read_text())
    assert len(names) >= 6
    missing = [n for n in names if f"| `{n}` |" not in USAGE]
    assert not missing, f"docs/usage.md lacks console scripts {missing}"


def test_the_two_fresh_machine_commands():
    assert "make demo" in README and "make test" in README
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in ci
