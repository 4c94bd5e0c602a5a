"""Benchmark: the squared-norm closed form vs the paper's eq. 7 (plain norms, SOCP) as the learner's
correction objective (``learner.objective``).

1. **Solve time of one run** (the goal: eq. 7 for 201 path samples x 7 joints in <= 30 ms). The
   data are real: a 7-DOF panda-class arm with a 3 kg payload (the planner benchmark's case) and
   the default scenario's plant mismatch kinds (friction, damping, armature), 2 iterations of the
   offline loop; the timed problem is the learner's second step (dtau of run 1 on the 201-point
   grid, alpha_prev = alpha_0). The same for the default scenario (6 joints). Timed:
   ``ModelCorrectionLearner.solve`` only (the objective's part of a learning step); ``first`` is
   a fresh learner's first call (builds the cone program), ``median`` the median of ``--runs``
   calls of a learner that keeps it (as in the loop), wall and CPU (process) time.
2. **Learning bar on the default scenario**: ``ur5e_payload`` (squared), ``ur5e_payload_paper``
   (paper, its own weights) and, for contrast, paper with the squared form's weights. Per
   iteration the duration vs the oracle T*, max commanded torque / limit, RMS tracking error
   ratio to iteration 0 and the smoothness of alpha (total variation along s summed over joints,
   N m; ``rough``: RMS of its second difference, N m); the first iteration meeting the bar
   (:func:`ilc_experiment.convergence.first_iteration_at_bar`); the last alpha's change from the
   previous one (RMS, N m, and the joints whose alpha did not move, < 1e-6 N m); the median solve
   time of the learning steps, re-run on the recorded runs.

Usage: ``python benchmarks/objective.py [--json PATH] [--runs 21] [--iterations 6]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np
from ilc_experiment.convergence import first_iteration_at_bar
from ilc_experiment.learning_loop import OfflineResult, run_offline
from ilc_experiment.scenario import Scenario, load_scenario
from ilc_learner.learner import ModelCorrectionLearner
from ilc_learner.learner_params import learner_from_params
from planner import CASES  # the planner benchmark's 7-DOF case (this script's directory)
from robot_path.params import path_from_params, robot_from_params

LEARNING_CASES = (  # (label, scenario, parameter overrides)
    ("squared", "ur5e_payload", {}),
    ("paper", "ur5e_payload_paper", {}),
    ("paper, squared's weights", "ur5e_payload", {"learner.objective": "paper"}),
)


def panda_scenario() -> Scenario:
    """The default scenario's settings on the panda with the planner benchmark's payload/path."""
    base = load_scenario(None)
    case = CASES["panda"]
    p = dict(base.params)
    p.update({"scenario.name": "panda_payload_bench", "robot.description": "panda",
              "path.waypoints": [float(x) for w in case.waypoints for x in w],
              "plant.payload_mass": case.payload_kg, "plant.payload_com": list(case.payload_pos),
              "plant.payload_inertia": list(case.payload_inertia), "plant.damping": [1.0],
              "plant.frictionloss": [1.5], "plant.armature": [0.1],
              "controller.kp": [400.0], "controller.kd": [40.0],
              # the default's per-joint (6-DOF) options, as one value for the 7 joints
              "plant.link_mass_scale": [1.0], "plant.stribeck_static": [1.5],
              "plant.ripple_amplitude": [0.0], "sim.torque_scale_error": [0.0],
              "sim.torque_bias": [0.0]})
    robot = robot_from_params(p)
    return Scenario(base.file, p, robot, path_from_params(p, robot))


def with_overrides(name: str, overrides: dict) -> Scenario:
    sc = load_scenario(name)
    sc.params.update(overrides)
    return sc


def learning_problems(scenario: Scenario, result: OfflineResult
                      ) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """(dtau on the grid, previous alpha) of each learning step of ``result``, re-learned from
    its recorded runs (the learner is deterministic: checked against the loop's alpha)."""
    learner = learner_from_params(scenario.params, scenario.robot, scenario.path)
    out = []
    prev = None
    for i in sorted(result.runs):
        rd = result.runs[i]
        measured = rd.run if rd.measured is None else rd.measured  # what the learner got
        learned = learner.learn(measured, rd.reference, prev, i)
        np.testing.assert_allclose(learned.correction.alpha, rd.correction.alpha, atol=1e-9)
        out.append((learned.diagnostics.dtau_grid, None if prev is None else prev.alpha))
        prev = rd.correction
    return out


def time_solves(make: callable, dtau: np.ndarray, prev: np.ndarray | None, runs: int) -> dict:
    """First call of a fresh learner and median over ``runs`` calls of a kept one, s."""
    fresh = make()
    w0, c0 = time.perf_counter(), time.process_time()
    fresh.solve(dtau, prev)
    first_wall, first_cpu = time.perf_counter() - w0, time.process_time() - c0
    kept = make()
    kept.solve(dtau, prev)
    wall, cpu = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        kept.solve(dtau, prev)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return {"first_wall_s": first_wall, "first_cpu_s": first_cpu,
            "median_wall_s": statistics.median(wall), "median_cpu_s": statistics.median(cpu)}


def solve_benchmark(runs: int) -> list[dict]:
    records = []
    paper_weights = load_scenario("ur5e_payload_paper").params
    for label, sc in (("panda+3kg", panda_scenario()), ("ur5e+5kg", load_scenario(None))):
        res = run_offline(sc, 2, with_oracle=False)
        dtau, prev = learning_problems(sc, res)[1]
        for objective in ("squared", "paper"):
            params = dict(sc.params, **({"learner.objective": "paper",
                                         "learner.gamma1": paper_weights["learner.gamma1"],
                                         "learner.gamma2": paper_weights["learner.gamma2"],
                                         "learner.gamma3": paper_weights["learner.gamma3"]}
                                        if objective == "paper" else {}))

            def make(params: dict = params, sc: Scenario = sc) -> ModelCorrectionLearner:
                return learner_from_params(params, sc.robot, sc.path)

            rec = {"case": label, "objective": objective, "samples": dtau.shape[0],
                   "joints": dtau.shape[1], "runs": runs}
            rec.update(time_solves(make, dtau, prev, runs))
            records.append(rec)
    return records


def total_variation(alpha: np.ndarray) -> float:
    return float(np.abs(np.diff(alpha, axis=0)).sum())


def roughness(alpha: np.ndarray) -> float:
    """RMS of the second difference of alpha along s over grid and joints, N m (noise, kinks)."""
    return float(np.sqrt(np.mean(np.diff(alpha, 2, axis=0) ** 2)))


def learning_benchmark(iterations: int) -> list[dict]:
    records = []
    for label, name, overrides in LEARNING_CASES:
        sc = with_overrides(name, overrides)
        res = run_offline(sc, iterations)
        recs = res.summary.iterations
        t_star = res.summary.oracle.duration_s
        learner = learner_from_params(sc.params, sc.robot, sc.path)
        solve_s, solve_cpu_s = [], []
        for dtau, prev in learning_problems(sc, res):
            w0, c0 = time.perf_counter(), time.process_time()
            learner.solve(dtau, prev)
            solve_s.append(time.perf_counter() - w0)
            solve_cpu_s.append(time.process_time() - c0)
        last, before = res.runs[max(res.runs)], res.runs[max(res.runs) - 1]
        change = np.sqrt(np.mean((last.correction.alpha - before.correction.alpha) ** 2, axis=0))
        records.append({
            "label": label, "scenario": sc.name, "objective": sc.params.get("learner.objective",
                                                                            "squared"),
            "gamma": [sc.params[f"learner.gamma{k}"] for k in (1, 2, 3)],
            "oracle_duration_s": t_star,
            "bar_iteration": first_iteration_at_bar(recs, t_star),
            "iterations": [{"iteration": r.iteration, "duration_rel_err": r.duration_s / t_star - 1,
                            "max_torque_ratio": r.max_torque_ratio,
                            "rms_error_ratio": r.rms_tracking_error_rad
                            / recs[0].rms_tracking_error_rad,
                            "alpha_tv_nm": total_variation(res.runs[r.iteration].correction.alpha),
                            "alpha_roughness_nm": roughness(res.runs[r.iteration].correction.alpha)}
                           for r in recs],
            "last_alpha_tv_nm": total_variation(last.correction.alpha),
            "last_alpha_change_rms_nm": float(np.sqrt(np.mean(change ** 2))),
            "last_frozen_joints": int((change < 1e-6).sum()),
            "median_solve_s": statistics.median(solve_s),
            "median_solve_cpu_s": statistics.median(solve_cpu_s),
        })
    return records


def print_tables(solve: list[dict], learning: list[dict]) -> None:
    load = os.getloadavg()
    print(f"correction solve of one run (learner.solve; load average {load[0]:.2f} on "
          f"{os.cpu_count()} cores: shared machine, figures disturbed by other processes)")
    head = (f"{'case':<11}{'objective':<10}{'M x n':>9}{'first ms':>10}{'median ms':>11}"
            f"{'median cpu ms':>15}")
    print(head)
    print("-" * len(head))
    for r in solve:
        print(f"{r['case']:<11}{r['objective']:<10}{r['samples']:>5} x {r['joints']}"
              f"{1e3 * r['first_wall_s']:>10.2f}{1e3 * r['median_wall_s']:>11.2f}"
              f"{1e3 * r['median_cpu_s']:>15.2f}")
    print()
    print("learning on the default scenario (T/T* - 1 %, max tau/limit, RMS error / iteration 0's)")
    for r in learning:
        bar = r["bar_iteration"]
        print(f"{r['label']} ({r['scenario']}, g = {r['gamma']}): bar met at iteration "
              f"{bar if bar is not None else 'none (within 5)'}; last alpha TV "
              f"{r['last_alpha_tv_nm']:.1f} N m, change {r['last_alpha_change_rms_nm']:.4f} N m "
              f"RMS ({r['last_frozen_joints']} joint(s) unchanged); median solve "
              f"{1e3 * r['median_solve_s']:.2f} ms ({1e3 * r['median_solve_cpu_s']:.2f} ms CPU)")
        print(f"{'iter':>6}{'T/T*-1 %':>10}{'tau/lim':>9}{'e/e0':>9}{'alpha TV':>10}"
              f"{'rough':>8}")
        for it in r["iterations"]:
            print(f"{it['iteration']:>6}{100 * it['duration_rel_err']:>10.3f}"
                  f"{it['max_torque_ratio']:>9.3f}{it['rms_error_ratio']:>9.4f}"
                  f"{it['alpha_tv_nm']:>10.1f}{it['alpha_roughness_nm']:>8.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the records to this JSON file")
    parser.add_argument("--runs", type=int, default=21, help="solves per median")
    parser.add_argument("--iterations", type=int, default=6, help="learning iterations (>= 2)")
    args = parser.parse_args()
    if args.runs < 1 or args.iterations < 2:
        parser.error("--runs must be >= 1 and --iterations >= 2")
    solve = solve_benchmark(args.runs)
    learning = learning_benchmark(args.iterations)
    print_tables(solve, learning)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"load_average": os.getloadavg(), "solve": solve,
                                         "learning": learning}, indent=2) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
