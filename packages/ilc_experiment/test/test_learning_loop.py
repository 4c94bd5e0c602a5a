"""The learning loop (offline, no ROS) on real MuJoCo + pinocchio: issue 3's bar and sanity
cases."""

from __future__ import annotations

import numpy as np
import pytest
from ilc_experiment.convergence import meets_learning_bar
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import load_scenario


def _exact(scenario_name: str):
    """The scenario with the true plant equal to the nominal model and no noise."""
    sc = load_scenario(scenario_name)
    for key in ("plant.payload_mass",):
        sc.params[key] = 0.0
    for key in ("plant.damping", "plant.frictionloss", "plant.armature", "plant.stribeck_static",
                "plant.ripple_amplitude"):
        sc.params[key] = [0.0]
    sc.params["plant.link_mass_scale"] = [1.0]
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
          if meets_learning_bar(r, first, summary.oracle.duration_s)]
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


@pytest.mark.parametrize("mode", ["alpha", "hybrid"])
def test_default_scenario_reaches_the_bar(mode):
    """Both modes meet issue 3's bar (the paper's alpha keeps it with the plant options of
    issue 11: per-link mass scale, Stribeck friction, torque ripple)."""
    sc = load_scenario(None)
    assert sc.name == "ur5e_payload"
    sc.params["learner.mode"] = mode
    if mode == "alpha":
        # Physical runs: an approach move on the nominal model leaves the arm resting where the
        # PD balances the payload's unmodelled gravity, about 0.04 rad off on the elbow (the
        # hybrid mode's identified payload brings it within 0.01 rad).
        sc.params["experiment.start_tolerance"] = 0.05
    res = run_offline(sc, 6)
    _bar(res.summary)
    # the oracle itself respects the limits on the plant
    assert res.summary.oracle.max_torque_ratio <= 1.0


def test_default_scenario_has_realistic_sensing_on():
    """The default scenario's bar above holds with its joint_states as a real robot publishes
    them (500 Hz, jitter, drops, torque delay/scale/bias, encoder resolution); what the learner
    got is that stream, not the controller-rate record."""
    sc = load_scenario(None)
    assert sc.params["sim.joint_states_rate_hz"] == 500.0
    assert sc.params["sim.drop_rate"] > 0 and sc.params["sim.torque_delay"] > 0
    res = run_offline(sc, 1, with_oracle=False)
    rd = res.runs[0]
    assert rd.measured.t.size < 0.5 * rd.run.t.size  # decimated and with drops
    assert not np.array_equal(rd.measured.t, rd.run.t[::2][:rd.measured.t.size])  # jittered


@pytest.mark.parametrize("name", ["ur5_urdf", "panda_urdf"])
def test_vendor_urdf_scenarios_reach_the_bar(name):
    """Issue 10: the example-robot-data URDFs as they are, with realistic sensing."""
    sc = load_scenario(name)
    assert str(sc.robot.description).endswith(".urdf")
    res = run_offline(sc, 6)
    _bar(res.summary)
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
    from robot_sim.sim_params import mismatch_from_params
    from robot_sim.true_plant import true_plant_model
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


def test_a_learned_plan_shorter_than_t_star_needs_more_torque_than_planned():
    """What T* is (docs/method.md, "The oracle"): the shortest plan the true plant can follow
    within the planned torque. A learned plan shorter than T* is not such a plan: evaluated
    with the true model (the oracle's) its reference needs more than the planned torque. On
    this scenario iterations 4 and 7 end below T*."""
    from robot_sim.sim_params import mismatch_from_params
    from robot_sim.true_plant import true_plant_model

    sc = load_scenario("planar2_payload")
    res = run_offline(sc, 8)
    true_robot = true_plant_model(str(sc.robot.description), None,
                                  mismatch_from_params(sc.params, sc.robot.dof))
    planned = sc.robot.limits.effort * sc.params["planner.effort_scale"]

    def true_torque_ratio(rd) -> float:
        ref = rd.reference
        tau = true_robot.inverse_dynamics(ref.positions, ref.velocities, ref.accelerations)
        return float(np.max(np.abs(tau) / planned))

    t_star = res.summary.oracle.duration_s
    # the oracle's own reference: within 2 % (Coulomb's sign flips between grid points)
    assert true_torque_ratio(res.oracle_run) < 1.02
    shorter = [r.iteration for r in res.summary.iterations if r.duration_s < t_star]
    assert shorter, [r.duration_s for r in res.summary.iterations]
    for i in shorter:
        assert true_torque_ratio(res.runs[i]) > 1.05, i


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
def test_protective_stop_aborts_the_run_and_nothing_is_learned():
    """controller.max_following_error below iteration 0's tracking error: the run is stopped,
    recorded with its figures, no correction is learned and the loop stops saying why."""
    sc = load_scenario("planar2_payload")
    sc.params["controller.max_following_error"] = 0.02  # rad; iteration 0 reaches ~0.1
    res = run_offline(sc, 3, with_oracle=False)
    summary = res.summary
    assert len(summary.iterations) == 1 and not res.runs  # no correction
    assert np.isnan(summary.iterations[0].alpha_norm)
    assert summary.stop_reason.startswith("error: iteration 0: run aborted: protective stop at "
                                          "t = ")
    assert "exceeds controller.max_following_error = 0.02 rad; nothing learned" in \
        summary.stop_reason


def _feasible(r) -> bool:
    return r.max_torque_ratio <= 1.0 and r.saturated_fraction == 0.0


@pytest.mark.parametrize("name", ["planar2_payload", "ur5e_payload"])
def test_hybrid_is_feasible_from_iteration_1_and_within_half_a_percent_by_2(name):
    """Issue 11's goal for ``learner.mode: hybrid`` (the shipped default)."""
    sc = load_scenario(name)
    assert sc.params["learner.mode"] == "hybrid"
    res = run_offline(sc, 3)
    recs, t_star = res.summary.iterations, res.summary.oracle.duration_s
    assert not _feasible(recs[0])  # the nominal model's plan
    for r in recs[1:]:
        assert _feasible(r), r
        assert r.rms_tracking_error_rad <= recs[0].rms_tracking_error_rad / 10
    assert abs(recs[2].duration_s / t_star - 1.0) <= 0.005, (recs[2].duration_s, t_star)
    assert recs[2].identified["payload_mass_kg"] == pytest.approx(sc.params["plant.payload_mass"],
                                                                  rel=0.2)


@pytest.mark.parametrize("name", ["planar2_payload", "ur5e_payload"])
def test_safe_start_holds_then_keeps_every_run_inside_the_limits(name):
    """``experiment.safe_start`` in hybrid mode (issue 11's goal): iteration 0 holds the path
    start, whose holding torques identify the payload; no run saturates more than 1 % of its
    samples or lags by more than 0.05 rad, and the target (RMS error <= 1/10 of iteration 0's,
    within 0.5 % of T*) is reached by iteration 3."""
    sc = load_scenario(name)
    sc.params["experiment.safe_start"] = True
    assert sc.params["learner.mode"] == "hybrid"
    res = run_offline(sc, 4)
    recs, t_star = res.summary.iterations, res.summary.oracle.duration_s
    hold = res.runs[0].reference
    assert recs[0].duration_s == pytest.approx(sc.params["experiment.safe_start_hold"])
    np.testing.assert_allclose(hold.positions, sc.path.q(np.zeros(hold.t.size)), atol=1e-12)
    assert not res.runs[0].correction.alpha.any()  # a hold teaches alpha nothing
    # the hold's torques alone identify the payload's mass
    assert recs[0].identified["payload_mass_kg"] == pytest.approx(sc.params["plant.payload_mass"],
                                                                  rel=0.35)
    for r in recs:
        assert r.saturated_fraction <= 0.01 and r.max_tracking_error_rad <= 0.05, r
    assert recs[1].duration_s > 2.0 * t_star  # the first moving run is slow
    last = recs[3]
    assert _feasible(last) and last.rms_tracking_error_rad <= recs[0].rms_tracking_error_rad / 10
    assert abs(last.duration_s / t_star - 1.0) <= 0.005, (last.duration_s, t_star)


def test_without_the_hold_the_slow_first_run_sags_beyond_0p05_rad():
    """Why the hold: on ur5e a slow first run with the unknown 5 kg payload sags by its gravity
    torque / kp where the path holds the arm out, beyond 0.05 rad, however slow."""
    sc = load_scenario("ur5e_payload")
    sc.params.update({"experiment.safe_start": True, "experiment.safe_start_hold": 0.0})
    recs = run_offline(sc, 1).summary.iterations
    assert recs[0].saturated_fraction == 0.0
    assert recs[0].max_tracking_error_rad > 0.05


def test_the_smooth_scenario_turns_the_limit_on():
    from topt_planner.planner_params import planner_settings_from_params

    sc = load_scenario("ur5e_smooth")
    settings = planner_settings_from_params(sc.params)
    assert settings.rate_limits(sc.robot.dof).tolist() == [30000.0] * 6
    default = planner_settings_from_params(load_scenario(None).params)
    assert default.rate_limits(6) is None  # off by default


def test_physical_runs_start_at_the_path_start_after_approach_moves():
    """The default scenario with physical runs (its default): the plant is never reset; every
    run after the first starts within experiment.start_tolerance of the path start after an
    approach move of at most 2 s executed from where the last run left the arm; the bar holds
    (duration within 0.5 % of T* by iteration 3)."""
    sc = load_scenario(None)
    assert not sc.params.get("sim.teleport_to_start", False)
    res = run_offline(sc, 4)
    tolerance = sc.params.get("experiment.start_tolerance", 0.01)
    q_start = sc.path.q(0.0)
    for i, rd in res.runs.items():
        assert np.abs(rd.run.q_m[0] - q_start).max() <= tolerance, i
        assert np.abs(rd.run.qd_m[0]).max() <= 0.02, i
        if i == 0:  # the plant starts at rest at the path start
            assert not rd.approaches
            continue
        assert rd.approaches, i
        move, moved = rd.approaches[0]
        assert move.duration <= 2.0
        # from where the previous run left the arm, to the path start, never a jump
        previous = res.runs[i - 1].run
        np.testing.assert_allclose(move.positions[0], previous.q_m[-1], atol=0.02)
        np.testing.assert_allclose(move.positions[-1], q_start, atol=1e-12)
        assert np.abs(np.diff(moved.q_m, axis=0)).max() < 0.01
    recs, t_star = res.summary.iterations, res.summary.oracle.duration_s
    assert abs(recs[3].duration_s / t_star - 1.0) <= 0.005
    _bar(res.summary, within_iterations=3)


def test_references_at_100_hz_meet_the_bar():
    """planner.reference_rate_hz 100: a tenth of the points, interpolated by the controller as
    the JTC does (quintic); the learning bar still holds."""
    sc = load_scenario(None)
    sc.params["planner.reference_rate_hz"] = 100.0
    res = run_offline(sc, 4)
    for rd in res.runs.values():
        assert rd.reference.t.size <= rd.reference.duration * 100 + 2
        assert rd.reference.t.size >= rd.reference.duration * 100 - 1
    recs, t_star = res.summary.iterations, res.summary.oracle.duration_s
    assert abs(recs[3].duration_s / t_star - 1.0) <= 0.005
    _bar(res.summary, within_iterations=3)
