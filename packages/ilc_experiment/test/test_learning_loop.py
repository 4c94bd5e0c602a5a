"""The learning loop (offline, no ROS) on real MuJoCo + pinocchio: issue 3's bar and sanity
cases."""

from __future__ import annotations

import numpy as np
import pytest
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import load_scenario


def _exact(scenario_name: str):
    """The scenario with the true plant equal to the nominal model and no noise."""
    sc = load_scenario(scenario_name)
    for key in ("plant.payload_mass",):
        sc.params[key] = 0.0
    for key in ("plant.damping", "plant.frictionloss", "plant.armature"):
        sc.params[key] = [0.0]
    for key in ("sim.noise_q_std", "sim.noise_qd_std", "sim.noise_tau_std"):
        sc.params[key] = 0.0
    return sc


def test_exact_model_keeps_alpha_near_zero_and_duration_constant():
    sc = _exact("planar2_payload")
    res = run_offline(sc, 3)
    recs = res.summary.iterations
    assert len(recs) == 3
    effort = sc.robot.limits.effort
    for rd in res.runs.values():
        # alpha below 1 % of every joint's torque limit
        assert np.max(np.abs(rd.correction.alpha) / effort) < 0.01
    d = [r.duration_s for r in recs]
    assert max(d) - min(d) < 1e-3 * d[0]
    assert recs[-1].max_torque_ratio < 1.0
    # the oracle is the same problem: same duration
    assert res.summary.oracle.duration_s == pytest.approx(d[0], rel=1e-4)


def _bar(summary, within_iterations: int = 5):
    """Issue 3's bar: iteration 0 saturates; by iteration `within_iterations` the commanded
    torque stays within the limits, RMS error <= 1/10 of iteration 0's, duration within 2 % of
    T*."""
    recs = summary.iterations
    first = recs[0]
    assert first.max_torque_ratio > 1.0 and first.saturated_fraction > 0.0
    ok = [r for r in recs[1:within_iterations + 1]
          if r.max_torque_ratio <= 1.0
          and r.rms_tracking_error_rad <= first.rms_tracking_error_rad / 10
          and abs(r.duration_s / summary.oracle.duration_s - 1.0) <= 0.02]
    assert ok, [(r.iteration, r.max_torque_ratio, r.rms_tracking_error_rad, r.duration_s)
                for r in recs]
    return ok[0]


def test_loop_converges_on_the_2dof_arm():
    sc = load_scenario("planar2_payload")
    res = run_offline(sc, 6)
    hit = _bar(res.summary)
    # and it stays there
    last = res.summary.iterations[-1]
    assert last.max_torque_ratio <= 1.0
    assert hit.iteration <= 5


def test_default_scenario_reaches_the_bar():
    sc = load_scenario(None)
    assert sc.name == "ur5e_payload"
    res = run_offline(sc, 6)
    _bar(res.summary)
    # the oracle itself respects the limits on the plant
    assert res.summary.oracle.max_torque_ratio <= 1.0


def test_alpha_is_tied_to_the_path_not_to_time():
    """Corrections of successive runs (different durations) live on the same s grid in [0, 1]."""
    sc = load_scenario("planar2_payload")
    res = run_offline(sc, 3, with_oracle=False)
    durations = [rd.reference.duration for rd in res.runs.values()]
    assert len(set(np.round(durations, 4))) > 1
    grids = [rd.correction.s for rd in res.runs.values()]
    for g in grids[1:]:
        np.testing.assert_array_equal(g, grids[0])
    assert grids[0][0] == 0.0 and grids[0][-1] == 1.0


def test_default_path_is_torque_limited_on_30_percent_of_the_grid():
    """The default scenario is not a speed-limited path: for the true plant, some joint torque
    limit is active on >= 30 % of the planner's grid intervals."""
    from robot_path.true_plant import true_plant_model
    from robot_sim.sim_params import mismatch_from_params
    from topt_planner.planner import TimeOptimalPlanner
    from topt_planner.planner_params import planner_settings_from_params

    sc = load_scenario(None)
    true_robot = true_plant_model(str(sc.robot.description), None,
                                  mismatch_from_params(sc.params, sc.robot.dof))
    planner = TimeOptimalPlanner(true_robot, sc.path, planner_settings_from_params(sc.params))
    res = planner.plan()
    assert res.ok
    b, a = res.law.b, res.law.a
    rows = planner.rows(np.zeros_like(planner.coef.g), b)
    torque = np.array([lab.startswith("torque") for lab in rows.labels])
    val = rows.P[:, torque] * a[:, None] + rows.Q[:, torque] * b[:-1, None]
    tol = 1e-6 * (rows.hi[:, torque] - rows.lo[:, torque])
    active = (val >= rows.hi[:, torque] - tol) | (val <= rows.lo[:, torque] + tol)
    assert active.any(axis=1).mean() >= 0.30


def test_rate_limited_loop_converges_and_every_reference_keeps_the_limit():
    """planner.torque_rate_limit at half the bang-bang plan's largest feed-forward step."""
    from topt_planner.verification import torque_rate_ratio

    sc = load_scenario("planar2_payload")
    limit = 12500.0  # N m/s; the unlimited iteration 0 steps by 25.0 N m in 1 ms
    sc.params["planner.torque_rate_limit"] = [limit]
    res = run_offline(sc, 5)
    hit = _bar(res.summary)
    assert hit.iteration <= 4
    names = sc.robot.joint_names
    for rd in res.runs.values():
        assert torque_rate_ratio(rd.reference, np.full(2, limit), names).ratio <= 1.001
    # the smooth plans still converge to the (smooth) oracle
    last = res.summary.iterations[-1]
    assert abs(last.duration_s / res.summary.oracle.duration_s - 1.0) < 0.005


def test_the_smooth_scenario_turns_the_limit_on():
    from topt_planner.planner_params import planner_settings_from_params

    sc = load_scenario("ur5e_smooth")
    settings = planner_settings_from_params(sc.params)
    assert settings.rate_limits(sc.robot.dof).tolist() == [30000.0] * 6
    default = planner_settings_from_params(load_scenario(None).params)
    assert default.rate_limits(6) is None  # off by default
