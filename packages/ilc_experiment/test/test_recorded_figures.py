"""External-robot mode's pure parts: run figures from joint states as a driver publishes them,
the collector's statuses against an external robot and its refusals, the robot check, the
first-motion preview."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ilc_experiment.diagnostics_collector import EXTERNAL_STATUS_FIGURES, DiagnosticsCollector
from ilc_experiment.external_robot import (
    external_defaults,
    first_motion_preview,
    robot_ready,
)
from ilc_experiment.recorded_figures import RECORDED_RUN_STATUS, RecordedRunFigures
from ilc_experiment.scenario import load_scenario
from ilc_experiment.summary import ExperimentSummary, table
from ilc_ros_common.diagnostics_contract import LEARNER_STATUS, PLANNER_STATUS, SIM_STATUS
from ilc_ros_common.run_identity import approach_tag, iteration_tag
from robot_path.joint_selection import JointSelectionError
from robot_path.measured_run import MeasuredRun
from robot_path.reference import JointReference
from robot_path.run_metrics import run_metrics

NAMES = ("a", "b")
LIMIT = np.array([10.0, 5.0])
DT = 0.002


def reference(duration: float = 1.0) -> JointReference:
    t = np.arange(0.0, duration + 1e-9, DT)
    q = np.stack([np.sin(t), 0.5 * t], axis=1)
    qd = np.stack([np.cos(t), np.full_like(t, 0.5)], axis=1)
    qdd = np.stack([-np.sin(t), np.zeros_like(t)], axis=1)
    return JointReference(NAMES, t, q, qd, qdd, effort=np.zeros_like(q))


def driver_stream(figs: RecordedRunFigures, ref: JointReference, start: float, scale: np.ndarray
                  ) -> MeasuredRun:
    """Joint states of the reference lagging 0.01 rad, published as a driver does: names
    alphabetical with a finger joint first, effort in units of ``1 / scale``. Returns the run in
    model order and N m."""
    t = np.arange(-0.1, ref.duration + 0.3, DT)
    q = np.stack([np.sin(t), 0.5 * t], axis=1) - 0.01
    qd = np.zeros_like(q)
    tau = np.stack([12.0 * np.sin(3 * t), 2.0 * np.cos(t)], axis=1)  # joint a saturates at 10
    for i, ti in enumerate(t):
        figs.joint_state(start + ti, ("a_finger", "a", "b"), [0.04, *q[i]], [0.0, *qd[i]],
                         [0.0, *(tau[i] / scale)])
    inside = (t >= -1e-9)
    return MeasuredRun(NAMES, t[inside], q[inside], qd[inside], tau[inside])


def test_figures_are_run_metrics_of_the_model_joints_in_n_m():
    scale = np.array([2.0, 4.0])
    figs = RecordedRunFigures(NAMES, LIMIT, DT, effort_scale=scale)
    ref = reference()
    figs.reference(reference(0.5), 9.0, approach_tag(3))  # an approach: no run
    figs.reference(reference(0.7), 10.0, iteration_tag(3))  # replaced by the retry below
    figs.reference(ref, 10.0, iteration_tag(3))
    run = driver_stream(figs, ref, 10.0, scale)
    assert figs.approaches == 1 and figs.complete(3) and not figs.complete(4)
    assert figs.run_end(3) == pytest.approx(11.0)
    got = figs.figures(3)
    want = run_metrics(run, ref, LIMIT)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert got["max_tracking_error_rad"] == pytest.approx(0.01, abs=1e-9)
    assert got["max_torque_ratio"] == pytest.approx(1.2, rel=1e-3)  # 12 N m on a 10 N m limit
    assert 0.0 < got["saturated_fraction"] < 1.0
    np.testing.assert_allclose(figs.latest_position(), run.q_m[-1])


def test_figures_of_a_run_without_joint_states_or_reference_are_nan():
    figs = RecordedRunFigures(NAMES, LIMIT, DT)
    assert math.isnan(figs.figures(0)["rms_tracking_error_rad"])
    figs.reference(reference(), 5.0, iteration_tag(0))
    out = figs.figures(0)
    assert math.isnan(out["rms_tracking_error_rad"]) and out["duration_s"] == pytest.approx(1.0)
    assert not figs.complete(0) and figs.latest_position() is None


def test_joint_states_without_a_model_joint_are_refused_naming_it():
    figs = RecordedRunFigures(NAMES, LIMIT, DT)
    with pytest.raises(JointSelectionError, match=r"\['b'\]"):
        figs.joint_state(1.0, ("a", "c"), [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])


def test_external_collector_takes_the_run_figures_from_the_runner_and_keeps_refusals():
    col = DiagnosticsCollector(figures=dict(EXTERNAL_STATUS_FIGURES))
    assert SIM_STATUS not in col.figures and RECORDED_RUN_STATUS in col.figures
    col.add(PLANNER_STATUS, 0, "", {"iteration": "0", "duration_s": "2.0", "plan_time_s": "0.1"})
    col.add(SIM_STATUS, 0, "", {"iteration": "0", "rms_tracking_error_rad": "9",
                                "max_tracking_error_rad": "9", "max_torque_ratio": "9",
                                "saturated_fraction": "9"})  # the robot's own: ignored
    col.add(LEARNER_STATUS, 2, "iteration 0: refusing to learn: never left the start",
            {"iteration": "0"})
    col.add(LEARNER_STATUS, 2, "cannot write the state file", {"iteration": "-1"})
    col.add(LEARNER_STATUS, 0, "", {"iteration": "0", "dtau_norm": "1", "alpha_norm": "2"})
    assert col.pop_completed() == []
    col.add(RECORDED_RUN_STATUS, 0, "", {"iteration": "0", "rms_tracking_error_rad": "0.01",
                                         "max_tracking_error_rad": "0.02",
                                         "max_torque_ratio": "0.5", "saturated_fraction": "0"})
    (rec,) = col.pop_completed()
    assert (rec.rms_tracking_error_rad, rec.max_torque_ratio, rec.alpha_norm) == (0.01, 0.5, 2.0)
    assert col.refusals == [{"iteration": 0,
                             "reason": "iteration 0: refusing to learn: never left the start"}]
    summary = ExperimentSummary(iterations=[rec], refusals=col.refusals)
    assert "learner refused run 0: iteration 0: refusing to learn: never left the start" \
        in table(summary)
    assert summary.to_json()["refusals"] == col.refusals


def test_robot_ready_needs_a_publisher_and_a_controller_other_than_the_runners():
    own = ("ilc_experiment_monitor", "run_recorder")
    assert robot_ready(["driver"], ["jtc"], own) == (True, "")
    ok, missing = robot_ready([], ["run_recorder"], own)
    assert not ok and "joint_states publisher" in missing and "trajectory topic" in missing
    assert robot_ready(["driver"], ["ilc_experiment_monitor"], own)[0] is False


def test_safe_start_is_the_default_unless_the_scenario_says_otherwise():
    assert external_defaults({}) == {"experiment.safe_start": True}
    assert external_defaults({"experiment.safe_start": False}) == {}


def test_first_motion_preview_is_the_approach_then_run_0():
    sc = load_scenario("planar2_payload")
    q_start = sc.path.q(np.zeros(1))[0]
    q_end = sc.path.q(np.ones(1))[0]
    pv = first_motion_preview(sc, q_end)
    np.testing.assert_allclose(pv.positions[0], q_end)
    assert np.max(np.abs(pv.positions - q_start), axis=1).min() < 1e-9  # it reaches the start
    assert pv.positions.shape == pv.velocities.shape == pv.torques.shape
    assert pv.what.startswith("approach to the path start") and "run 0" in pv.what
    assert pv.duration_s > 0.2
