"""The approach move (robot_path.approach) on the shipped robots: rest to rest, within the scaled
limits, the shortest such blend, and failures that name the joint."""

from __future__ import annotations

import numpy as np
import pytest
from ilc_experiment.scenario import load_scenario
from robot_path.approach import (
    OVERSHOOT,
    REST_VELOCITY,
    ApproachError,
    at_rest,
    at_start,
    blend,
    plan_approach,
)
from robot_path.params import path_from_params, robot_from_params
from robot_path.reference import JointReference, validate_reference

DT = 1e-3


def _robot_and_ends(name: str):
    params = load_scenario(name).params
    robot = robot_from_params(params)
    path = path_from_params(params, robot)
    return robot, path.q(np.array([1.0]))[0], path.q(np.array([0.0]))[0]


def test_the_blend_is_rest_to_rest_with_its_stated_peaks():
    x = np.linspace(0, 1, 100001)
    p, dp, ddp = blend(x)
    assert p[0] == 0 and p[-1] == 1 and dp[0] == dp[-1] == 0 and ddp[0] == ddp[-1] == 0
    assert np.max(dp) == pytest.approx(15 / 8, rel=1e-8)
    assert np.max(np.abs(ddp)) == pytest.approx(10 / np.sqrt(3), rel=1e-6)
    assert np.allclose(np.gradient(p, x), dp, atol=1e-6)


@pytest.mark.parametrize("scenario", ["ur5e_payload", "planar2_payload", "panda_urdf"])
def test_from_the_path_end_to_its_start_within_the_scaled_limits(scenario):
    robot, q_end, q_start = _robot_and_ends(scenario)
    lim = robot.limits
    move = plan_approach(robot, q_end, q_start, DT, scale=0.8)
    s = move.samples
    assert np.array_equal(s.q[0], q_end) and np.allclose(s.q[-1], q_start, atol=1e-12)
    assert np.abs(s.qd[[0, -1]]).max() < 1e-12 and np.abs(s.qdd[[0, -1]]).max() < 1e-12
    assert (np.abs(s.qd) <= 0.8 * lim.velocity + 1e-9).all()
    assert (np.abs(s.qdd) <= 0.8 * lim.acceleration + 1e-9).all()
    assert move.max_torque_ratio <= 1.0
    ref = JointReference(robot.joint_names, s.t, s.q, s.qd, s.qdd, effort=s.effort)
    validate_reference(ref, robot.joint_names, lim)
    # the shortest: 1 % faster breaks a velocity or acceleration bound (or the effort bound)
    faster = plan_approach(robot, q_end, q_start, DT, scale=0.8 / 0.99 ** 2)
    assert faster.duration < move.duration


def test_the_default_scenario_approach_takes_at_most_two_seconds():
    robot, q_end, q_start = _robot_and_ends("ur5e_payload")
    assert plan_approach(robot, q_end, q_start, DT, scale=0.8).duration <= 2.0


def test_no_distance_is_a_short_hold():
    robot, _, q_start = _robot_and_ends("planar2_payload")
    move = plan_approach(robot, q_start, q_start, DT, min_duration=0.2)
    assert move.duration == pytest.approx(0.2) and np.allclose(move.samples.q, q_start)


def test_bad_positions_and_scales_are_named():
    robot, q_end, q_start = _robot_and_ends("planar2_payload")
    with pytest.raises(ApproachError, match="measured position is not finite"):
        plan_approach(robot, np.array([np.nan, 0.0]), q_start, DT)
    with pytest.raises(ApproachError, match="target position of joint 'joint1'"):
        plan_approach(robot, q_end, np.array([10.0, 0.0]), DT)
    with pytest.raises(ApproachError, match="expected 2"):
        plan_approach(robot, q_end, np.zeros(3), DT)
    with pytest.raises(ApproachError, match="scale"):
        plan_approach(robot, q_end, q_start, DT, scale=1.5)


def test_an_arm_too_heavy_to_hold_is_refused_naming_the_joint():
    robot, q_end, q_start = _robot_and_ends("planar2_payload")
    weak = robot.limits.__class__(**{**robot.limits.__dict__,
                                     "effort": robot.limits.effort * 0.01})
    heavy = robot.__class__(robot.name, robot.model, weak, coulomb=robot.coulomb,
                            viscous=robot.viscous, description=robot.description,
                            locked=robot.locked)
    with pytest.raises(ApproachError, match="holding joint 'joint1'"):
        plan_approach(heavy, q_end, q_start, DT)


def test_the_start_check_needs_rest_and_the_start_within_the_tolerance():
    names = ("shoulder", "elbow")
    start = np.array([0.3, -0.2])
    assert at_start(start + 0.009, np.array([0.0, REST_VELOCITY]), start, 0.01, names) == \
        (True, "")
    ok, why = at_start(start, np.array([0.0, -0.03]), start, 0.01, names)
    assert not ok and why == "joint 'elbow' moves at -0.03 rad/s (at rest: |qd| <= 0.02 rad/s)"
    ok, why = at_start(start + np.array([0.02, -0.5]), np.zeros(2), start, 0.01, names)
    assert not ok and why == "joint 'elbow' is -0.5000 rad from the path start (tolerance " \
                             "0.01 rad)"
    ok, why = at_start(np.array([np.nan, 0.0]), np.zeros(2), start, 0.01)
    assert not ok and why == "the measured state of joint 0 is not finite"
    ok, why = at_start(np.zeros(3), np.zeros(3), start, 0.01)
    assert not ok and "3 positions and 3 velocities for 2 joints" in why
    assert at_rest(np.array([0.02, -0.02])) and not at_rest(np.array([0.0, 0.021]))
    assert not at_rest(np.array([np.nan]))


def test_an_approach_ends_where_the_start_check_passes():
    robot, q_end, q_start = _robot_and_ends("ur5e_payload")
    assert not at_start(q_end, np.zeros(robot.dof), q_start, 0.01)[0]
    s = plan_approach(robot, q_end, q_start, DT, scale=0.8).samples
    assert at_start(s.q[-1], s.qd[-1], q_start, 1e-9, robot.joint_names) == (True, "")


def test_an_overshoot_past_a_limit_starts_the_move_at_the_limit():
    robot, _, q_start = _robot_and_ends("planar2_payload")
    lim = robot.limits
    past = np.array([lim.upper[0] + 0.5 * OVERSHOOT, q_start[1]])
    move = plan_approach(robot, past, q_start, DT)
    assert move.samples.q[0, 0] == lim.upper[0] and np.allclose(move.samples.q[-1], q_start)
    with pytest.raises(ApproachError, match="measured position of joint 'joint1'"):
        plan_approach(robot, np.array([lim.upper[0] + 2 * OVERSHOOT, q_start[1]]), q_start, DT)
