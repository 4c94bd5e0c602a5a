"""Torque-rate-limited plans on real robots (pinocchio): the limit holds on the sampled
feed-forward, the other limits still hold densely, alpha and viscous friction are included."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from robot_path.params import ParamsError
from robot_path.path_correction import PathCorrection
from robot_path.path_dynamics import smoothed_coulomb_sign
from robot_path.smooth_time_law import SmoothTimeLaw
from topt_planner.planner import PlannerSettings, TimeOptimalPlanner
from topt_planner.planner_params import planner_settings_from_params
from topt_planner.verification import dense_limit_ratios, torque_rate_ratio

N = 200
SPEC = importlib.util.spec_from_file_location(
    "rate_all_rows", Path(__file__).resolve().parents[3] / "benchmarks" / "rate_all_rows.py")
rate_all_rows = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(rate_all_rows)
PLANNERS = {"highs": TimeOptimalPlanner, "highs_full": rate_all_rows.AllRowsPlanner}


def _plan(robot, path, limit, correction=None, solver="highs", **kw):
    settings = PlannerSettings(grid_intervals=N, torque_rate_limit=limit, **kw)
    planner = PLANNERS[solver](robot, path, settings)
    return planner, planner.plan(correction)


def _rate_checks(planner, result, correction=None):
    """Rate ratio of the 1 kHz feed-forward and of a 10 kHz resampling, dense other limits."""
    robot = planner.robot
    limit = planner.rate_limit
    khz = torque_rate_ratio(result.trajectory, limit, robot.joint_names)
    fine = torque_rate_ratio(planner.sample(result.law, correction, 1e-4), limit,
                             robot.joint_names)
    dense = dense_limit_ratios(robot, planner.path, result.law, correction, density=10)
    return khz, fine, dense


def test_rate_limit_holds_on_the_sampled_feed_forward(planar2, planar2_path):
    _, free = _plan(planar2, planar2_path, ())
    assert free.ok
    free_step = torque_rate_ratio(free.trajectory, np.ones(2), planar2.joint_names).max_step
    durations = [free.duration]
    for limit in (2000.0, 500.0, 100.0):
        planner, res = _plan(planar2, planar2_path, (limit,))
        assert res.ok, res.message
        assert isinstance(res.law, SmoothTimeLaw)
        khz, fine, dense = _rate_checks(planner, res)
        print(f"L={limit}: T={res.duration:.5f} s, ratio 1 kHz {khz.ratio:.6f}, 10 kHz "
              f"{fine.ratio:.6f}, SCP {res.scp_iterations}, dense {dense}")
        assert khz.ratio <= 1.001 and fine.ratio <= 1.001
        assert khz.ratio > 0.99  # the limit is active: the plan is as fast as it allows
        assert khz.max_step < free_step
        assert dense.torque <= 1.0006 and dense.acceleration <= 1.0006
        assert dense.velocity <= 1.002
        traj = res.trajectory
        tau = planar2.inverse_dynamics(traj.q, traj.qd, traj.qdd)
        assert np.allclose(tau, traj.effort, atol=1e-9)  # feed-forward = model torque
        assert np.all(traj.qd[0] == 0) and np.all(traj.qd[-1] == 0)
        assert np.allclose(traj.qdd[0], 0) and np.allclose(traj.qdd[-1], 0, atol=1e-6)
        # the SCP's duration model (constant-acceleration interval times) vs the law's exact one
        assert res.extras["rate_durations"][-1] == pytest.approx(res.duration, rel=3e-3)
        durations.append(res.duration)
    assert np.all(np.diff(durations) > 0), durations


def test_a_loose_limit_costs_almost_nothing(planar2, planar2_path):
    _, free = _plan(planar2, planar2_path, ())
    _, res = _plan(planar2, planar2_path, (1e7,))
    assert res.ok, res.message
    assert res.duration == pytest.approx(free.duration, rel=1e-3)
    assert res.duration >= free.duration


def test_alpha_and_viscous_friction_are_in_the_rate(planar2, planar2_path):
    robot = planar2.with_friction(np.array([0.0, 0.0]), np.array([3.0, 1.5]))
    s = np.linspace(0, 1, 201)
    corr = PathCorrection(s, np.stack([4.0 * np.sin(12 * s), -2.0 * np.cos(8 * s)], axis=1),
                          planar2.joint_names)
    planner, res = _plan(robot, planar2_path, (300.0,), corr)
    assert res.ok, res.message
    khz, fine, dense = _rate_checks(planner, res, corr)
    # the controller-rate samples hold the limit; between them alpha's kinks (it is linear
    # between its 201 samples, off the planner grid) leave a few 1e-3 at 10 kHz
    assert khz.ratio <= 1.001 and khz.ratio > 0.99 and fine.ratio <= 1.005
    assert dense.torque <= 1.0006
    tau = robot.inverse_dynamics(res.trajectory.q, res.trajectory.qd, res.trajectory.qdd)
    assert np.allclose(tau + corr.at(res.trajectory.s), res.trajectory.effort, atol=1e-9)
    # a plan made without alpha breaks the limit once alpha is added: alpha's slope counts
    _, plain = _plan(robot, planar2_path, (300.0,))
    traj = plain.trajectory
    with_alpha = replace(traj, effort=traj.effort + corr.at(traj.s))
    assert torque_rate_ratio(with_alpha, planner.rate_limit, robot.joint_names).ratio > 1.01


def test_per_joint_limits_and_zero_means_off(planar2, planar2_path):
    planner, res = _plan(planar2, planar2_path, (0.0, 100.0))
    assert res.ok, res.message
    assert np.isinf(planner.rate_limit[0]) and planner.rate_limit[1] == 100.0
    khz = torque_rate_ratio(res.trajectory, planner.rate_limit, planar2.joint_names)
    assert khz.ratio <= 1.001 and khz.joint == "joint2"
    off = TimeOptimalPlanner(planar2, planar2_path, PlannerSettings(
        grid_intervals=N, torque_rate_limit=(0.0, 0.0)))
    assert off.rate_limit is None


def test_bad_limits_are_refused_with_a_clear_error(planar2, planar2_path):
    with pytest.raises(ValueError, match="torque_rate_limit must be finite and >= 0"):
        PlannerSettings(torque_rate_limit=(-5.0,)).validate()
    with pytest.raises(ValueError, match="needs 1 or 2 values"):
        TimeOptimalPlanner(planar2, planar2_path,
                           PlannerSettings(grid_intervals=N, torque_rate_limit=(1.0, 2.0, 3.0)))
    with pytest.raises(ParamsError, match="torque_rate_limit"):
        planner_settings_from_params({"planner.torque_rate_limit": [-1.0]})
    with pytest.raises(ParamsError, match="must be a list"):
        planner_settings_from_params({"planner.torque_rate_limit": "fast"})
    s = planner_settings_from_params({"planner.torque_rate_limit": [250.0]})
    assert s.torque_rate_limit == (250.0,) and s.rate_limits(2).tolist() == [250.0, 250.0]


def test_too_tight_a_limit_comes_back_as_a_status(planar2, planar2_path):
    """0.5 N m/s: gravity alone changes faster than that unless the arm all but stops."""
    _, res = _plan(planar2, planar2_path, (0.5,), max_duration=5.0)
    assert not res.ok and res.status == "infeasible" and res.trajectory is None
    assert "torque rate limit of joint 'joint" in res.message and " at s=" in res.message
    assert 0.0 <= res.failed_s <= 1.0



@pytest.mark.parametrize("limit", [500.0, 100.0])
def test_row_generation_agrees_with_the_full_lp(planar2, planar2_path, limit):
    """The planner's row generation gives the all-rows solver's plan (benchmarks/) with fewer
    rows."""
    plans = {}
    for solver in ("highs", "highs_full"):
        planner, res = _plan(planar2, planar2_path, (limit,), solver=solver)
        assert res.ok, res.message
        plans[solver] = (planner, res)
    new, old = plans["highs"][1], plans["highs_full"][1]
    assert new.duration == pytest.approx(old.duration, rel=1e-6)
    info = new.extras["rate_info"]
    assert info["solver"] == "highs" and max(info["lp_rows"]) < info["rows"]
    assert plans["highs_full"][1].extras["rate_info"]["lp_rows"] == \
        [info["rows"]] * len(plans["highs_full"][1].extras["rate_info"]["lp_rows"])
    assert info["max_violation"] <= 1e-6  # the exact rows at the result, every row
    khz, fine, dense = _rate_checks(*plans["highs"])
    assert khz.ratio <= 1.001 and fine.ratio <= 1.001 and khz.ratio > 0.99
    assert dense.torque <= 1.0006 and dense.acceleration <= 1.0006


@pytest.mark.parametrize("solver", ["highs", "highs_full"])
def test_an_infeasible_limit_names_joint_and_s_with_either_solver(planar2, planar2_path,
                                                                  solver):
    _, res = _plan(planar2, planar2_path, (0.5,), max_duration=5.0, solver=solver)
    assert not res.ok and res.status == "infeasible" and res.trajectory is None
    assert "torque rate limit of joint 'joint" in res.message and " at s=" in res.message
    assert f"s={res.failed_s:.4f}" in res.message


def test_coulomb_friction_is_smoothed_along_the_path_and_rate_limited(planar2, planar2_path):
    """Joint 2 reverses at s ~ 0.49: with the exact sign its feed-forward would step by 2 N m
    there and by 1-2 N m at start and end; the plan's smoothed sign keeps the limit."""
    robot = planar2.with_friction(np.array([2.0, 1.0]), np.array([0.0, 0.0]))
    planner, res = _plan(robot, planar2_path, (500.0,))
    assert res.ok, res.message
    khz, fine, dense = _rate_checks(planner, res)
    assert khz.ratio <= 1.001 and fine.ratio <= 1.001 and khz.ratio > 0.99
    assert dense.torque <= 1.0006
    traj = res.trajectory
    sign = smoothed_coulomb_sign(planar2_path, traj.s)
    tau = robot.inverse_dynamics(traj.q, traj.qd, traj.qdd, sign)
    assert np.allclose(tau, traj.effort, atol=1e-9)  # feed-forward = model, smoothed sign
    # at rest the feed-forward is the holding torque: no Coulomb step at start and end
    ends = traj.q[[0, -1]]
    hold = robot.rnea(ends, 0 * ends, 0 * ends)
    assert np.allclose(traj.effort[[0, -1]], hold, atol=1e-6)
    exact = replace(traj, effort=robot.inverse_dynamics(traj.q, traj.qd, traj.qdd))
    assert torque_rate_ratio(exact, planner.rate_limit, robot.joint_names).ratio > 2.0


def test_the_smoothed_coulomb_sign(planar2_path):
    s = np.linspace(0.0, 1.0, 100001)
    sign = smoothed_coulomb_sign(planar2_path, s)
    exact = np.sign(planar2_path.dq(s))
    assert np.all(sign[[0, -1]] == 0.0)  # at rest
    assert np.all(np.abs(np.diff(sign, axis=0)) < 1e-3)  # continuous (ramp 0.02 in s)
    far = np.abs(sign) == 1.0
    assert np.all(sign[far] == exact[far]) and far.mean() > 0.8
    assert np.all(sign * exact >= 0)  # never of the wrong sign
    assert np.any(np.diff(exact[:, 1]) != 0)  # joint 2 does reverse on this path
