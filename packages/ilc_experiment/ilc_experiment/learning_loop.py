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

Each run goes through the sequence of the ROS nodes (references shaped by
:func:`topt_planner.outgoing_reference.outgoing_reference`, ``planner.feedforward`` and
``planner.reference_rate_hz``):

* **Physical runs** (``sim.teleport_to_start: false``): the plant starts at rest at
  ``sim.initial_path_s`` (held there until its first motion, as the simulator holds it) and is
  never reset. Before run k the first measured sample at rest at
  or after the last motion's end (the settle samples of that motion, then the controller's hold
  in idle ticks, as the simulator publishes them) decides, as the planner's start check does
  (:func:`robot_path.approach.at_start`, ``experiment.start_tolerance``): at the path start the
  run goes, else an approach move (:func:`topt_planner.outgoing_reference.approach_reference` on
  the model planned with) is executed on the plant from its current state, and the check
  repeats, at most :data:`topt_planner.planner_protocol.MAX_APPROACHES` times. Each motion
  starts ``planner.start_delay`` s after the sample that decided it; the controller holds the
  last point until then (the JTC's segment from the measured state).
* **Teleported runs** (``true``): each run starts with the plant reset to its first point.

A run that fails :func:`robot_path.run_acceptance.check_run` (``learner.max_tracking_error``) is
refused as the learner refuses it and repeated through the start check, at most
:data:`topt_planner.planner_protocol.MAX_REFUSALS` times.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from ilc_learner.learner_params import NODE_PARAMS as LEARNER_NODE_PARAMS
from ilc_learner.learner_params import learner_from_params
from robot_path.approach import ApproachError, at_rest, at_start
from robot_path.description import chain_tip
from robot_path.measured_run import MeasuredRun
from robot_path.parametric import NormalEquations, ParametricCorrection
from robot_path.params import get
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference, ReferenceError
from robot_path.run_acceptance import check_run
from robot_path.run_metrics import run_metrics
from robot_sim.plant import Execution, MujocoPlant
from robot_sim.sim_params import (
    initial_position,
    mismatch_from_params,
    plant_from_params,
    run_seed,
    sensor_stream,
    settle_time,
)
from robot_sim.sim_protocol import SimConfig
from robot_sim.true_plant import joint_load, ripple_torque, true_plant_model
from topt_planner.iteration_planner import IterationPlanner, safe_start_from_params
from topt_planner.outgoing_reference import approach_reference, outgoing_reference
from topt_planner.planner import PlanResult, TimeOptimalPlanner
from topt_planner.planner_params import (
    planner_settings_from_params,
    protocol_settings_from_params,
)
from topt_planner.planner_protocol import MAX_APPROACHES, MAX_REFUSALS, ProtocolSettings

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
    #: the approach moves executed before the run (reference, plant record), in order
    approaches: list[tuple[JointReference, MeasuredRun]] = field(default_factory=list)
    #: why runs of this iteration were refused before this one was learned
    refusals: list[str] = field(default_factory=list)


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
    # shaped as the planner sends it (feed-forward, size) to the drive, executed from rest
    ref = outgoing_reference(res.trajectory, true_robot,
                             protocol_settings_from_params(p).outgoing)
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
    motions = _Motions(p, plant, protocol_settings_from_params(p), path)
    max_error = float(get(p, {s.name: s for s in LEARNER_NODE_PARAMS}[
        "learner.max_tracking_error"]))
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
        model = planner.model_for(parametric)
        ref = outgoing_reference(plan.trajectory, model, motions.settings.outgoing)
        approaches: list[tuple[JointReference, MeasuredRun]] = []
        refusals: list[str] = []
        while True:
            problem = motions.arrive(i, model, ref, approaches)
            if problem is not None:
                break
            ex = motions.execute(i, ref)
            run = ex.result()
            measured = sensor_stream(p, ex, i).run(ex)
            if ex.aborted:
                break
            verdict = check_run(measured, ref, max_error)
            if verdict.accepted:
                break
            refusals.append(f"iteration {i}: refusing to learn: the run did not follow its "
                            f"reference: {verdict.reason}")
            if len(refusals) > MAX_REFUSALS:
                problem = (f"iteration {i}: refused by the learner {len(refusals)} times "
                           f"({refusals[-1]}); not repeated again")
                break
        if problem is not None:
            summary.stop = StopDecision(StopKind.ERROR_REPORTED, f"error: {problem}")
            break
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
        result.runs[i] = RunData(ref, run, correction, measured=measured, parametric=parametric,
                                 approaches=approaches, refusals=refusals)
        if on_record:
            on_record(rec, summary.oracle)
        summary.stop = rule.should_stop(summary.iterations)
        if summary.stop is not None:
            break
    if learner.identifier is not None:
        result.identification = learner.identifier.state()
    return result


class _Motions:
    """The plant's motions of the offline loop, in the simulator's sequence (module docstring):
    ``settings`` are the planner's (start check, tolerance, start delay, outgoing shape)."""

    def __init__(self, params: dict, plant: MujocoPlant, settings: ProtocolSettings,
                 path) -> None:
        self.params = params
        self.plant = plant
        self.settings = settings
        self.settle = settle_time(params)
        self.idle_steps = max(1, round(SimConfig.from_params(params).idle_dt / plant.dt))
        self.teleport = not settings.start_check
        q0 = initial_position(params, path)
        self.q_start = np.asarray(path.q(0.0), float).ravel()
        self.hold: tuple[np.ndarray, np.ndarray | None] = (q0, None)
        self.last: tuple[Execution, MeasuredRun] | None = None  #: the last motion's
        self.lead = 0  #: controller periods from the plant's now to the next motion's start
        if not self.teleport:
            plant.reset(q0)

    def execute(self, iteration: int, ref: JointReference) -> Execution:
        """Execute ``ref`` on the plant (from its current state with physical runs)."""
        self.plant.reseed(run_seed(self.params, iteration))
        ex = self.plant.start(ref, self.settle, teleport=self.teleport,
                              lead=0 if self.teleport else self.lead,
                              hold_effort=None if self.teleport else self.hold[1])
        ex.advance()
        last = ex.n_samples - 1
        ff = ref.effort is not None and self.plant.interface == "effort"
        self.hold = (ex.q_r[last].copy(), ex.tau_ff[last].copy() if ff else None)
        self.last = (ex, sensor_stream(self.params, ex, iteration).run(ex))
        return ex

    def _decision(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured ``(q, qd)`` of the first sample at rest at or after the last motion's
        end (idle ticks of the hold after it, as the simulator publishes them); sets
        :attr:`lead` to the start delay after it."""
        dt, plant = self.plant.dt, self.plant
        delay = round(self.settings.start_delay / dt)
        if self.last is None:  # at rest where it starts, until the first motion
            self.lead = 0
            d = plant.mj_data
            return np.array(d.qpos), np.array(d.qvel)
        if self.last is not None:
            ex, measured = self.last
            after = np.flatnonzero(measured.t >= ex.reference.duration - 1e-9)
            for k in after:
                if at_rest(measured.qd_m[k]):
                    behind = ex.n_samples - round((measured.t[k] - ex.t[0]) / dt)
                    self.lead = max(0, delay - behind)  # the plant is n_samples steps on
                    return measured.q_m[k], measured.qd_m[k]
        for _ in range(round(600.0 / (self.idle_steps * dt))):  # the hold: idle ticks
            hold = plant.hold(*self.hold, self.idle_steps)
            hold.advance()
            _, q, qd, _ = hold.measured(hold.k - 1)
            if at_rest(qd):
                self.lead = max(0, delay - 1)  # the sample is one step before the plant's now
                return q.copy(), qd.copy()
        return q, qd

    def arrive(self, iteration: int, model, ref: JointReference,
               approaches: list[tuple[JointReference, MeasuredRun]]) -> str | None:
        """Bring the arm to the start of ``ref`` as the planner's start check does (physical
        runs; approach moves on ``model``, appended to ``approaches``); None when the run may
        start, else the planner's error."""
        if self.teleport:
            return None
        q_start = ref.positions[0]
        names = model.joint_names
        for n in range(MAX_APPROACHES + 1):
            q, qd = self._decision()
            ok, reason = at_start(q, qd, q_start, self.settings.start_tolerance, names)
            if ok:
                return None
            if n == MAX_APPROACHES:
                return (f"iteration {iteration}: the arm is not at the path start after {n} "
                        f"approach moves ({reason}); run {iteration} is not started")
            try:
                move = approach_reference(model, q, q_start, self.settings.outgoing)
            except (ApproachError, ReferenceError) as e:
                return f"iteration {iteration}: approach move refused: {e}"
            ex = self.execute(iteration, move)
            approaches.append((move, ex.result()))
        return None
