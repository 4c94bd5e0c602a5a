"""The plan of one learning iteration: safe-start limit schedule and the identified model."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.parametric import ParametricCorrection
from robot_path.params import ParamsError
from topt_planner.iteration_planner import IterationPlanner, SafeStart, safe_start_from_params
from topt_planner.planner import PlannerSettings, TimeOptimalPlanner


@pytest.fixture(scope="module")
def setup(planar2, planar2_path):
    return planar2, planar2_path, PlannerSettings(grid_intervals=200, effort_scale=0.95)


def test_safe_start_scales_the_limits_of_the_first_iterations_only(setup):
    robot, path, settings = setup
    safe = SafeStart(effort=(0.8, 0.9), velocity=(0.3, 0.8))
    assert safe.scales(0) == (0.8, 0.3) and safe.scales(1) == (0.9, 0.8)
    assert safe.scales(2) == safe.scales(7) == (1.0, 1.0)
    planner = IterationPlanner(robot, path, settings, safe)
    full = TimeOptimalPlanner(robot, path, settings).plan()
    plans = [planner.plan(i, None) for i in range(3)]
    assert all(p.ok for p in plans)
    # slower first, the full limits from iteration 2 on (the same plan as without safe start)
    assert plans[0].duration > plans[1].duration > plans[2].duration
    assert plans[2].duration == pytest.approx(full.duration, rel=1e-12)
    effort = robot.limits.effort
    peak0 = np.max(np.abs(plans[0].trajectory.effort) / effort)
    assert peak0 <= 0.8 * 0.95 * (1 + 1e-3)  # torque within the iteration-0 fraction
    vel0 = np.max(np.abs(plans[0].trajectory.qd) / robot.limits.velocity)
    assert vel0 <= 0.3 * (1 + 1e-3)


def test_safe_start_parameters_are_checked():
    assert safe_start_from_params({}) is None  # off by default
    on = safe_start_from_params({"experiment.safe_start": True})
    assert on is not None and on.scales(0)[0] < 1.0
    with pytest.raises(ParamsError, match=r"fractions must be in \(0, 1\]"):
        safe_start_from_params({"experiment.safe_start": True,
                                "experiment.safe_start_effort": [1.5]})


def test_plans_with_the_identified_parameters(setup):
    robot, path, settings = setup
    n = robot.dof
    ident = ParametricCorrection(robot.joint_names, "tool0",
                                 np.array([1.0, 0.0, 0.0, 0.0, 5e-4, 0, 5e-4, 0, 0, 5e-4]),
                                 np.full(n, 0.3), np.full(n, 0.2), np.full(n, 0.01), 0)
    planner = IterationPlanner(robot, path, settings)
    nominal = planner.plan(1, None)
    with_ident = planner.plan(1, None, ident)
    same = TimeOptimalPlanner(ident.apply(robot), path, settings).plan()
    assert with_ident.ok and with_ident.duration == pytest.approx(same.duration, rel=1e-12)
    assert with_ident.duration > nominal.duration  # a heavier, more frictional model is slower
    np.testing.assert_allclose(with_ident.trajectory.effort, same.trajectory.effort)
    other = ParametricCorrection(("a", "b"), "tool0", np.zeros(10), np.zeros(2), np.zeros(2),
                                 np.zeros(2))
    bad = planner.plan(1, None, other)
    assert not bad.ok and bad.status == "invalid_input" and "joints" in bad.message
