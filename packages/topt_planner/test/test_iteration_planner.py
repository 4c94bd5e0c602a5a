"""The plan of one learning iteration: safe-start limit schedule and the identified model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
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


def test_safe_start_holds_the_path_start_first_in_hybrid_mode_only():
    on = {"experiment.safe_start": True, "experiment.safe_start_hold": 1.5,
          "experiment.safe_start_effort": [0.5, 0.85],
          "experiment.safe_start_hold_effort": [0.9, 0.8],
          "experiment.safe_start_velocity": [0.2, 0.85]}
    hybrid = safe_start_from_params({**on, "learner.mode": "hybrid"})
    assert hybrid.hold == 1.5 and hybrid.holds(0) and not hybrid.holds(1)
    # the moving runs come after the hold, with the after-hold effort fractions
    assert hybrid.scales(1) == (0.9, 0.2) and hybrid.scales(2) == (0.8, 0.85)
    assert hybrid.scales(3) == (1.0, 1.0)
    alpha = safe_start_from_params({**on, "learner.mode": "alpha"})  # a hold teaches alpha nothing
    assert alpha.hold == 0.0 and not alpha.holds(0)
    assert alpha.scales(0) == (0.5, 0.2) and alpha.scales(1) == (0.85, 0.85)
    no_hold = safe_start_from_params({**on, "learner.mode": "hybrid",
                                      "experiment.safe_start_hold": 0.0})
    assert not no_hold.holds(0) and no_hold.scales(0) == (0.5, 0.2)
    with pytest.raises(ParamsError, match="hold must be finite and >= 0"):
        safe_start_from_params({**on, "learner.mode": "hybrid",
                                "experiment.safe_start_hold": -1.0})


def test_the_hold_stays_at_the_path_start_with_the_models_holding_torque(setup):
    robot, path, settings = setup
    safe = SafeStart(effort=(0.9,), velocity=(0.3,), hold=2.0)
    planner = IterationPlanner(robot, path, settings, safe)
    hold = planner.plan(0, None)
    traj = hold.trajectory
    assert hold.ok and hold.duration == pytest.approx(2.0, abs=1e-12)
    assert traj.t[0] == 0.0 and traj.t[-1] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(np.diff(traj.t), settings.sample_period, rtol=1e-9)
    q0 = path.q(np.array([0.0]))[0]
    np.testing.assert_array_equal(traj.q, np.broadcast_to(q0, traj.q.shape))
    assert not traj.qd.any() and not traj.qdd.any() and not traj.s.any()
    # at rest the feed-forward is the gravity torque (pinocchio's, independently)
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    np.testing.assert_allclose(traj.effort, np.broadcast_to(gravity, traj.effort.shape),
                               rtol=1e-9, atol=1e-9)
    # with an identified 1 kg payload the holding torque holds it too
    n = robot.dof
    ident = ParametricCorrection(robot.joint_names, "tool0",
                                 np.array([1.0, 0.0, 0.0, 0.0, 5e-4, 0, 5e-4, 0, 0, 5e-4]),
                                 np.zeros(n), np.zeros(n), np.zeros(n), 0)
    heavy = planner.hold(2.0, None, ident).trajectory.effort[0]
    model = ident.apply(robot).model
    np.testing.assert_allclose(heavy, pin.computeGeneralizedGravity(model, model.createData(), q0),
                               rtol=1e-9, atol=1e-9)
    assert abs(heavy[0]) > abs(gravity[0]) + 1.0  # 1 kg at the tool: > 1 N m more at joint 1
    moving = planner.plan(1, None)  # the first moving run: the schedule's first fractions
    assert moving.ok and moving.trajectory.s[-1] == pytest.approx(1.0)
    assert np.max(np.abs(moving.trajectory.qd) / robot.limits.velocity) <= 0.3 * (1 + 1e-3)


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


def test_a_step_is_planned_timed_and_a_failure_returned(planar2, planar2_path):
    planner = IterationPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=50))
    result, seconds = planner.plan_step(0, None)
    assert result.ok and result.duration > 0 and seconds > 0
    broken = IterationPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=50))
    broken.planner = None  # a planner that raises
    error, seconds = broken.plan_step(0, None)
    assert isinstance(error, AttributeError) and seconds >= 0
