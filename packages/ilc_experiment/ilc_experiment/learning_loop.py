"""The learning loop as a library function (no ROS): plan, simulate, learn, re-plan.

Iteration i plans with alpha_(i-1) (alpha_(-1) = 0), executes the reference on the MuJoCo true
plant, and learns alpha_i from the measured run. The oracle is the planner with the true plant's
model (payload, mass scales, armature, Coulomb = frictionloss, viscous = damping, the torque
ripple as an exact additive torque along the path; not the Stribeck excess), executed on the
same plant: T* is the shortest plan the true plant can follow within the planned torque (a
learned plan can be shorter only by needing more torque than planned somewhere, or by the
Stribeck excess the oracle does not model, which acts only at joint speeds below a few Stribeck
velocities: docs/method.md).

The learner gets the run as the joint_states report it (``robot_sim.sensing``: rate, jitter,
drops, torque delay, scale, bias, encoder resolution), the figures come from the plant's own
controller-rate record. A run ended by the protective stop is recorded with its figures and no
correction, and the loop stops there (the learner refuses an aborted run: it does not cover
the reference).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from ilc_learner.learner_params import learner_from_params
from robot_path.description import chain_tip
from robot_path.measured_run import MeasuredRun
from robot_path.parametric import NormalEquations, ParametricCorrection
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference
from robot_path.run_metrics import run_metrics
from robot_sim.sim_params import (
    mismatch_from_params,
    plant_from_params,
    run_seed,
    sensor_stream,
    settle_time,
)
from robot_sim.true_plant import joint_load, ripple_torque, true_plant_model
from topt_planner.iteration_planner import IterationPlanner, safe_start_from_params
from topt_planner.planner import PlanResult, TimeOptimalPlanner
from topt_planner.planner_params import planner_settings_from_params

from ilc_experiment.scenario import Scenario
from ilc_experiment.stop_decision import StopDecision, StopKind
from ilc_experiment.summary import ExperimentSummary, IterationRecord, OracleRecord


@dataclass
class RunData:
    """What one iteration produced (kept for plots and tests)."""

    reference: JointReference
    run: MeasuredRun
    correction: PathCorrection
    measured: MeasuredRun | None = None  # what the learner got (the joint_states)
    parametric: ParametricCorrection | None = None


@dataclass
class OfflineResult:
    summary: ExperimentSummary
    runs: dict[int, RunData] = field(default_factory=dict)
    oracle_run: RunData | None = None
    #: hybrid mode: the identification's normal equations after the last run
    identification: NormalEquations | None = None


def record_from(iteration: int, plan: PlanResult, plan_time_s: float, metrics: dict[str, float],
                dtau_norm: float, alpha_norm: float,
                identified: dict[str, float] | None = None) -> IterationRecord:
    """The per-iteration record (same construction in both modes)."""
    return IterationRecord(
        iteration=iteration, duration_s=plan.duration,
        rms_tracking_error_rad=metrics["rms_tracking_error_rad"],
        max_tracking_error_rad=metrics["max_tracking_error_rad"],
        max_torque_ratio=metrics["max_torque_ratio"],
        saturated_fraction=metrics["saturated_fraction"],
        dtau_norm=dtau_norm, alpha_norm=alpha_norm, plan_time_s=plan_time_s,
        identified=dict(identified or {}))


def oracle_correction(scenario: Scenario, samples: int = 4001) -> PathCorrection | None:
    """The plant's torque ripple along the path as an exact additive torque (the oracle models
    it; it does not model the Stribeck excess, see ``robot_sim.true_plant``). None: no ripple."""
    robot, path = scenario.robot, scenario.path
    load = joint_load(mismatch_from_params(scenario.params, robot.dof, chain_tip(robot.model)),
                      robot.dof)
    if not load.ripple_amplitude.any():
        return None
    s = np.linspace(0.0, 1.0, samples)
    return PathCorrection(s, ripple_torque(load, path.q(s)), robot.joint_names)


def compute_oracle(scenario: Scenario) -> tuple[OracleRecord, RunData | None]:
    """Plan with the true plant's model and execute that on the plant."""
    p = scenario.params
    mismatch = mismatch_from_params(p, scenario.robot.dof, chain_tip(scenario.robot.model))
    true_robot = true_plant_model(scenario.robot, p.get("robot.limits") or None, mismatch)
    planner = TimeOptimalPlanner(true_robot, scenario.path, planner_settings_from_params(p))
    res = planner.plan(oracle_correction(scenario))
    if not res.ok:
        return OracleRecord(float("nan"), float("nan")), None
    ref = JointReference.from_samples(scenario.robot.joint_names, res.trajectory)
    plant = plant_from_params(p, scenario.robot)
    plant.reseed(run_seed(p, 0))
    run = plant.run(ref, settle_time(p))
    m = run_metrics(run, ref, scenario.robot.limits.effort)
    zero = PathCorrection.zero(scenario.robot.joint_names)
    return OracleRecord(res.duration, m["max_torque_ratio"]), RunData(ref, run, zero)


#: The oracle's plan may exceed the torque limits on the plant by this much (relative).
ORACLE_TORQUE_TOLERANCE = 0.02


def oracle_problem(scenario: Scenario, oracle: OracleRecord, data: RunData | None) -> str | None:
    """Why the controller cannot follow even the true model's plan (None: it can): no oracle
    plan, or its run on the plant commands more than (1 + :data:`ORACLE_TORQUE_TOLERANCE`) x the
    torque limit, or saturates. Names the worst joint and what to change."""
    if data is None:
        return ("the oracle (the planner with the true plant's model) finds no plan along the "
                "path: the true plant cannot move along it within its limits (raise the limits "
                "or change path.waypoints)")
    robot = scenario.robot
    limit = robot.limits.effort
    tau = data.run.tau_cmd if data.run.tau_cmd is not None else data.run.tau_m
    inside = data.run.t <= data.reference.duration + 1e-9
    ratio = (np.abs(tau[inside]) / limit).max(axis=0)
    sat = float(np.mean(data.run.saturated[inside])) if data.run.saturated is not None else 0.0
    if ratio.max() <= 1.0 + ORACLE_TORQUE_TOLERANCE and sat == 0.0:
        return None
    j = int(np.argmax(ratio))
    gains = scenario.gains
    source = "from the model" if gains is not None and gains.source == "model" else "given"
    kp_kd = (f" (kp {gains.kp[j]:.4g} N m/rad, kd {gains.kd[j]:.4g} N m s/rad, {source})"
             if gains is not None else "")
    return (f"the controller cannot follow even the true model's plan: on the plant the oracle's "
            f"plan (T* = {oracle.duration_s:.4f} s) commands {ratio[j]:.3g} x the torque limit "
            f"{limit[j]:g} N m of joint '{robot.joint_names[j]}' and saturates {100 * sat:.1f} % "
            f"of the samples; change the gains of that joint{kp_kd} (controller.kp/kd, or "
            "controller.bandwidth_hz/damping_ratio), raise controller.rate_hz, or give more "
            "torque headroom (planner.effort_scale, the effort limits)")


def run_offline(scenario: Scenario, iterations: int | None = None,
                on_record: Callable[[IterationRecord, OracleRecord | None], None] | None = None,
                with_oracle: bool = True, identification: NormalEquations | None = None,
                margin: np.ndarray | None = None) -> OfflineResult:
    """Run the learning loop on ``scenario``; ``on_record`` is called after every iteration.

    ``identification`` (hybrid mode): normal equations of earlier runs (a robot model file) the
    identification starts from; iteration 0 then plans with their identified parameters.
    ``margin``: ``(n,)`` N m taken off the torque limits while no alpha is known for the path."""
    p = scenario.params
    rule = scenario.stop_rule(iterations)
    robot, path = scenario.robot, scenario.path
    summary = ExperimentSummary(scenario=dict(p), mode="offline")
    result = OfflineResult(summary)
    if with_oracle:
        summary.oracle, result.oracle_run = compute_oracle(scenario)
    planner = IterationPlanner(robot, path, planner_settings_from_params(p),
                               safe_start_from_params(p), margin=margin)
    plant = plant_from_params(p, robot)
    learner = learner_from_params(p, robot, path)
    correction: PathCorrection | None = None
    parametric: ParametricCorrection | None = None
    if identification is not None and learner.identifier is not None:
        learner.identifier.restore(identification)
        parametric = learner.identifier.solve()
    for i in range(rule.max_iterations):
        t0 = time.perf_counter()
        plan = planner.plan(i, correction, parametric)
        plan_time = time.perf_counter() - t0
        if not plan.ok:
            summary.stop = StopDecision(StopKind.PLANNING_FAILED,
                                        f"iteration {i}: planning {plan.status}: {plan.message}")
            break
        ref = JointReference.from_samples(robot.joint_names, plan.trajectory)
        plant.reseed(run_seed(p, i))
        ex = plant.start(ref, settle_time(p))
        ex.advance()
        run = ex.result()
        measured = sensor_stream(p, ex, i).run(ex)
        metrics = run_metrics(run, ref, robot.limits.effort)
        if ex.aborted:
            summary.iterations.append(record_from(i, plan, plan_time, metrics, float("nan"),
                                                  float("nan")))
            summary.stop = StopDecision(StopKind.RUN_ABORTED,
                                        f"error: iteration {i}: run aborted: "
                                        f"{ex.abort_reason}; nothing learned")
            if on_record:
                on_record(summary.iterations[-1], summary.oracle)
            break
        learned = learner.learn(measured, ref, correction, i)
        correction, parametric = learned.correction, learned.parametric
        rec = record_from(i, plan, plan_time, metrics, learned.dtau_norm, learned.alpha_norm,
                          None if parametric is None else parametric.figures())
        summary.iterations.append(rec)
        result.runs[i] = RunData(ref, run, correction, measured=measured, parametric=parametric)
        if on_record:
            on_record(rec, summary.oracle)
        summary.stop = rule.should_stop(summary.iterations)
        if summary.stop is not None:
            break
    if learner.identifier is not None:
        result.identification = learner.identifier.state()
    return result
