"""Planner on real robots: dense limit checks, viscous-friction SCP, infeasible and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.limits import LimitsError
from robot_path.path import JointPath, PathError
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.robot_model import load_robot
from robot_path.time_law import TimeLaw
from topt_planner.planner import PlannerSettings, TimeOptimalPlanner
from topt_planner.verification import dense_limit_ratios

# Limits hold at the interval midpoints (for the averaged end coefficients) and within
# interval_tolerance at the ends; 1e-4 more for what is left between grid points.
BOUND = 1.0 + PlannerSettings().interval_tolerance + 1e-4


def _dense_trajectory_check(robot, path, result, correction=None):
    """Every limit at 10x the grid (torque by rnea + friction + alpha) and on the 1 kHz samples."""
    ratios = dense_limit_ratios(robot, path, result.law, correction, density=10)
    traj = result.trajectory
    lim = robot.limits
    tau = robot.inverse_dynamics(traj.q, traj.qd, traj.qdd)
    if correction is not None:
        tau = tau + correction.at(traj.s)
    assert np.allclose(tau, traj.effort, atol=1e-9)  # the feed-forward is the model torque
    sampled = (np.max(np.abs(tau) / lim.effort), np.max(np.abs(traj.qd) / lim.velocity),
               np.max(np.abs(traj.qdd) / lim.acceleration))
    return ratios, sampled


def test_dense_check_of_the_resampled_trajectory(planar2, planar2_path):
    result = TimeOptimalPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=400)).plan()
    assert result.ok, result.message
    ratios, sampled = _dense_trajectory_check(planar2, planar2_path, result)
    # Limits are imposed at both ends of every interval: between them only O(ds^2) is left.
    assert ratios.torque <= BOUND and ratios.velocity <= BOUND
    assert ratios.acceleration <= BOUND
    assert max(sampled) <= BOUND
    # Time-optimal: some limit is active (torque of joint 1 on this path).
    assert ratios.torque > 0.999 and ratios.worst_torque_joint == "joint1"
    traj = result.trajectory
    assert np.all(np.diff(traj.t) > 0) and traj.t[-1] == pytest.approx(result.duration)
    assert np.allclose(np.diff(traj.t)[:-1], 0.001)
    assert np.allclose(traj.q[0], planar2_path.waypoints[0])
    assert np.allclose(traj.q[-1], planar2_path.waypoints[-1])
    assert np.all(traj.qd[0] == 0) and np.all(traj.qd[-1] == 0)


def test_scp_with_viscous_friction_converges_and_is_feasible(planar2, planar2_path):
    robot = planar2.with_friction(np.array([1.0, 0.5]), np.array([3.0, 1.5]))
    planner = TimeOptimalPlanner(robot, planar2_path, PlannerSettings(grid_intervals=400))
    result = planner.plan()
    assert result.ok, result.message
    history = result.extras["scp_durations"]
    print(f"SCP iterations: {result.scp_iterations}, durations {history}")
    assert 2 <= result.scp_iterations <= 10
    assert abs(history[-1] - history[-2]) <= 1e-9 * history[-1]
    ratios, sampled = _dense_trajectory_check(robot, planar2_path, result)
    assert ratios.torque <= BOUND and max(sampled) <= BOUND
    assert ratios.torque > 0.999
    # The plan that ignores the viscous term (= the first SCP iteration) is not tight for the
    # robot with it: the SCP result uses the friction torque and differs from it.
    first = TimeOptimalPlanner(robot.with_friction(robot.coulomb, np.zeros(2)), planar2_path,
                               PlannerSettings(grid_intervals=400)).plan()
    assert first.duration == pytest.approx(history[0], rel=1e-12)
    assert dense_limit_ratios(robot, planar2_path, first.law).torque < 0.99
    assert abs(result.duration / first.duration - 1.0) > 5e-4


def test_infeasible_gravity_names_the_joint_and_position(planar2, planar2_path):
    """Half the torque limit of joint 1 (20 N m) cannot hold the outstretched arm (27 N m)."""
    planner = TimeOptimalPlanner(planar2, planar2_path,
                                 PlannerSettings(grid_intervals=300, effort_scale=0.5))
    result = planner.plan()
    assert not result.ok and result.status == "infeasible"
    assert result.trajectory is None and result.law is None
    assert "joint1" in result.message and f"s={result.failed_s:.4f}" in result.message
    q = planar2_path.q(np.array([result.failed_s]))
    gravity = planar2.rnea(q, np.zeros_like(q), np.zeros_like(q))[0]
    assert abs(gravity[0]) > 0.5 * planar2.limits.effort[0]


def test_malformed_waypoints_are_rejected(planar2):
    with pytest.raises(PathError, match=r"waypoint 1 joint 0 is not finite"):
        JointPath(np.array([[0.0, 0.0], [np.nan, 1.0]]), planar2.joint_names)
    with pytest.raises(PathError, match=r"3 columns but the robot has 2 joints"):
        JointPath(np.zeros((3, 3)) + np.arange(3)[:, None], planar2.joint_names)
    with pytest.raises(ValueError, match=r"path has 3 joints but robot 'planar2' has 2"):
        TimeOptimalPlanner(planar2, JointPath(np.arange(6.0).reshape(2, 3)))
    with pytest.raises(ValueError, match=r"path joints .* do not match"):
        TimeOptimalPlanner(planar2, JointPath(np.eye(2), ("a", "b")))


def test_negative_limits_are_rejected(tmp_path):
    import shutil

    from robot_path.robot_model import models_dir
    shutil.copy(models_dir() / "planar2" / "planar2.xml", tmp_path / "planar2.xml")
    (tmp_path / "limits.yaml").write_text(
        "joints:\n  joint1: {effort: 40.0, velocity: 3.0}\n"
        "  joint2: {effort: -5.0, velocity: 4.0}\n")
    with pytest.raises(LimitsError, match=r"effort limit of joint 'joint2' must be > 0, got -5"):
        load_robot(str(tmp_path / "planar2.xml"))
    with pytest.raises(ValueError, match=r"effort_scale must be in \(0, 10\], got -1"):
        PlannerSettings(effort_scale=-1.0).validate()
    with pytest.raises(ValueError, match=r"grid_intervals must be an integer >= 2"):
        PlannerSettings(grid_intervals=1).validate()


def test_malformed_corrections_are_rejected(planar2, planar2_path):
    with pytest.raises(CorrectionError, match=r"alpha has shape \(5, 3\), expected \(5, 2\)"):
        PathCorrection(np.linspace(0, 1, 5), np.zeros((5, 3)), planar2.joint_names)
    with pytest.raises(CorrectionError,
                       match=r"alpha of joint .joint1. at path sample 1 .* is not finite"):
        PathCorrection(np.linspace(0, 1, 3), np.array([[0, 0], [np.inf, 0], [0, 0]]),
                       planar2.joint_names)
    planner = TimeOptimalPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=50))
    other = PathCorrection(np.linspace(0, 1, 3), np.zeros((3, 2)), ("shoulder", "elbow"))
    result = planner.plan(other)
    assert not result.ok and result.status == "invalid_input"
    assert "do not match the robot's ['joint1', 'joint2']" in result.message


def test_path_outside_position_limits_is_rejected(planar2):
    path = JointPath(np.array([[0.0, 0.0], [3.5, 0.0]]), planar2.joint_names)
    result = TimeOptimalPlanner(planar2, path, PlannerSettings(grid_intervals=50)).plan()
    assert not result.ok and result.status == "invalid_input"
    assert "position limits of joint 'joint1'" in result.message


def test_alpha_enters_the_torque_limits(planar2, planar2_path):
    """alpha shifts joint 1's torque window [-F - alpha, F - alpha] for T: the plan keeps the
    limits of T + alpha (not of T alone, where alpha relaxes a bound the plan uses) and its
    duration changes."""
    base = TimeOptimalPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=300))
    t0 = base.plan().duration
    s = np.linspace(0, 1, 11)
    without_alpha = []
    for sign in (+1.0, -1.0):
        corr = PathCorrection(s, np.column_stack([np.full(11, sign * 4.0), np.zeros(11)]),
                              planar2.joint_names)
        result = base.plan(corr)
        assert result.ok, result.message
        ratios = dense_limit_ratios(planar2, planar2_path, result.law, corr)
        assert ratios.torque <= BOUND
        without_alpha.append(dense_limit_ratios(planar2, planar2_path, result.law).torque)
        assert result.duration != pytest.approx(t0, rel=1e-4)
        assert np.allclose(result.trajectory.effort[:, 0] - corr.at(result.trajectory.s)[:, 0],
                           planar2.rnea(result.trajectory.q, result.trajectory.qd,
                                        result.trajectory.qdd)[:, 0])
    # 4 N m of a 40 N m limit used on the side alpha relaxes: T alone exceeds by ~10 %.
    assert max(without_alpha) > 1.05, without_alpha


def test_time_law_matches_its_profile(planar2, planar2_path):
    result = TimeOptimalPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=100)).plan()
    law = result.law
    again = TimeLaw.from_profile(law.s, law.b)
    assert again.duration == pytest.approx(result.duration, rel=1e-15)
    assert law.b[0] == 0.0 and law.b[-1] == 0.0 and np.all(law.b[1:-1] > 0)


def test_strict_mode_keeps_every_limit_between_grid_points(planar2, planar2_path):
    """interval_tolerance = 0: the limits hold at both ends of every interval, hence everywhere;
    the default (midpoint collocation) is faster by at most the first-order conservatism."""
    strict = TimeOptimalPlanner(planar2, planar2_path,
                                PlannerSettings(grid_intervals=400, interval_tolerance=0.0)).plan()
    default = TimeOptimalPlanner(planar2, planar2_path, PlannerSettings(grid_intervals=400)).plan()
    assert strict.ok and default.ok
    r = dense_limit_ratios(planar2, planar2_path, strict.law)
    assert r.torque <= 1.0 + 1e-4 and r.acceleration <= 1.0 + 1e-4
    assert default.duration <= strict.duration
    assert default.duration >= strict.duration * (1 - 5e-3)
