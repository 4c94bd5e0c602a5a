"""Why learned durations can fall below the oracle's T*: each plan checked against the true model.

Runs the offline learning loop (the same code as ``ilc-experiment --mode offline``) on a
scenario and on variants of it, and evaluates every reference, the oracle's included, with the
true plant's model (the oracle's model: payload, armature, Coulomb = frictionloss, viscous =
damping): ``true tau ratio`` = max over the 1 kHz reference samples and joints of
|T_true(q_r, qd_r, qdd_r)| / (effort_scale * limit), i.e. against the limits the planner plans
with. A plan with ratio <= 1 (+ ``planner.interval_tolerance``) is one the true plant can follow
within the planned torque; T* is the shortest such plan. Also printed: the applied torque ratio
measured on the plant and the max tracking error.

    python benchmarks/oracle_gap.py [--scenario NAME] [--iterations K] [--variants V ...]
                                    [--json FILE]

Variants: ``base`` (the scenario), ``no_coulomb`` (plant frictionloss 0, so MuJoCo's
regularized dry friction is out of the picture), ``fine_alpha`` (learner grid 801 samples instead
of the scenario's), ``stiff_pd`` (4x kp, 2x kd), ``no_noise``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np
from ilc_experiment.learning_loop import RunData, run_offline
from ilc_experiment.scenario import Scenario, load_scenario
from robot_path.run_metrics import run_metrics
from robot_sim.sim_params import mismatch_from_params
from robot_sim.true_plant import true_plant_model

VARIANTS = {
    "base": {},
    "no_coulomb": {"plant.frictionloss": [0.0]},
    "fine_alpha": {"learner.grid_samples": 801},
    "stiff_pd": "stiff",
    "no_noise": {"sim.noise_q_std": 0.0, "sim.noise_qd_std": 0.0, "sim.noise_tau_std": 0.0},
}


def variant(scenario: Scenario, name: str, iterations: int) -> Scenario:
    p = dict(scenario.params)
    change = VARIANTS[name]
    if change == "stiff":
        change = {"controller.kp": [4.0 * k for k in p["controller.kp"]],
                  "controller.kd": [2.0 * k for k in p["controller.kd"]]}
    p.update(change)
    p["experiment.iterations"] = iterations
    return replace(scenario, params=p)


def true_ratio(true_model, rd: RunData, planned_limit: np.ndarray) -> tuple[float, float]:
    """(max, share of samples above 1.01) of |T_true(reference)| / planned limit."""
    ref = rd.reference
    tau = true_model.inverse_dynamics(ref.positions, ref.velocities, ref.accelerations)
    r = np.max(np.abs(tau) / planned_limit, axis=1)
    return float(r.max()), float(np.mean(r > 1.01))


def measure(scenario: Scenario, name: str, iterations: int) -> dict:
    sc = variant(scenario, name, iterations)
    p = sc.params
    t0 = time.perf_counter()
    res = run_offline(sc)
    wall = time.perf_counter() - t0
    true_model = true_plant_model(str(sc.robot.description), p.get("robot.limits") or None,
                                  mismatch_from_params(p, sc.robot.dof))
    effort = sc.robot.limits.effort
    planned = effort * float(p.get("planner.effort_scale", 1.0))
    t_star = res.summary.oracle.duration_s
    rows = []
    for label, rd, dur in ([("oracle", res.oracle_run, t_star)]
                           + [(str(i), res.runs[i], r.duration_s)
                              for i, r in enumerate(res.summary.iterations)]):
        top, share = true_ratio(true_model, rd, planned)
        m = run_metrics(rd.run, rd.reference, effort)
        rows.append({"iteration": label, "duration_s": dur,
                     "gap_percent": 100.0 * (dur / t_star - 1.0),
                     "true_tau_ratio": top, "share_above_1_01": share,
                     "plant_tau_ratio": m["max_torque_ratio"],
                     "max_tracking_error_rad": m["max_tracking_error_rad"]})
    return {"variant": name, "t_star_s": t_star, "wall_s": wall, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="ur5e_payload")
    ap.add_argument("--iterations", type=int, default=6)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--json", default=None, help="also write the figures to this file")
    a = ap.parse_args(argv)
    scenario = load_scenario(a.scenario)
    out = [measure(scenario, v, a.iterations) for v in a.variants]
    print(f"scenario {a.scenario}: every reference against the true model (ratio to the "
          "planned torque limit, 1 kHz samples)")
    head = (f"{'variant':<11} {'iter':>6} {'T [s]':>8} {'T/T*-1 %':>9} {'true tau':>9} "
            f"{'>1.01 %':>8} {'plant tau':>9} {'max e rad':>10}")
    print(head)
    print("-" * len(head))
    for v in out:
        for r in v["rows"]:
            print(f"{v['variant']:<11} {r['iteration']:>6} {r['duration_s']:>8.4f} "
                  f"{r['gap_percent']:>+9.3f} {r['true_tau_ratio']:>9.3f} "
                  f"{100 * r['share_above_1_01']:>8.1f} {r['plant_tau_ratio']:>9.3f} "
                  f"{r['max_tracking_error_rad']:>10.2e}")
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
