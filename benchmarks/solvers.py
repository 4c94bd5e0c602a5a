"""Benchmark of the solvers for the discretized time-optimal problem (why the planner uses the
reachability sweeps).

The same problem (stage rows, node bounds and grid of ``TimeOptimalPlanner`` for the 7-DOF panda
with a 3 kg payload along the benchmark path of ``benchmarks/planner.py``) at N = 200, 500, 2000,
solved by the reachability sweeps and by each casadi solver of ``benchmarks/casadi_solver.py``
(IPOPT on the convex NLP, fatrop on the same NLP as an optimal-control problem with detected stage
structure, HiGHS on the LP ``max sum b``). Prints median wall times over ``--runs`` runs (problem
construction and solve separately for casadi), the duration, its relative difference to the
reachability solution (negative: the solver found a faster profile) and the largest relative
constraint violation of the solution (0: feasible).

Usage: ``python benchmarks/solvers.py [--runs 5] [--grids 200 500 2000] [--solvers ...]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from robot_path.time_law import TimeLaw
from topt_planner.planner import PlannerSettings, TimeOptimalPlanner
from topt_planner.reachability import solve_reachability

sys.path.insert(0, str(Path(__file__).resolve().parent))
from casadi_solver import SOLVERS, solve_casadi  # the cross-check solvers live beside this script
from planner import load_case


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per median")
    parser.add_argument("--grids", nargs="+", type=int, default=[200, 500, 2000])
    parser.add_argument("--solvers", nargs="+", default=list(SOLVERS), choices=list(SOLVERS))
    parser.add_argument("--robot", default="panda", choices=["panda", "ur5e"])
    args = parser.parse_args()
    robot, path, case = load_case(args.robot)
    print(f"{args.robot} + {case.payload_kg:g} kg payload, medians of {args.runs} runs "
          f"(build = casadi problem construction)")
    head = (f"{'N':>6} {'solver':<13}{'build ms':>10}{'solve ms':>11}{'total ms':>11}"
            f"{'iter':>6}{'duration s':>13}{'vs reach':>11}{'max viol':>10}  status")
    print(head)
    print("-" * len(head))
    for n in args.grids:
        planner = TimeOptimalPlanner(robot, path, PlannerSettings(grid_intervals=n))
        rows = planner.rows(np.zeros_like(planner.coef.g), None)
        times, ref = [], None
        for _ in range(args.runs):
            t0 = time.perf_counter()
            ref = solve_reachability(rows, planner.b_max, planner.ds)
            times.append(time.perf_counter() - t0)
        t_ref = TimeLaw.from_profile(planner.grid, ref.b).duration
        med = 1e3 * statistics.median(times)
        print(f"{n:>6} {'reachability':<13}{0.0:>10.1f}{med:>11.1f}{med:>11.1f}{'':>6}"
              f"{t_ref:>13.7f}{0.0:>11.2e}{0.0:>10.0e}  ok")
        for name in args.solvers:
            build, solve, res = [], [], None
            for _ in range(args.runs):
                res = solve_casadi(rows, planner.b_max, planner.ds, name)
                build.append(res.info["build_s"])
                solve.append(res.info["solve_s"])
            b, s = 1e3 * statistics.median(build), 1e3 * statistics.median(solve)
            viol = f"{res.info.get('max_violation', float('nan')):>10.0e}"
            if res.ok:
                t = TimeLaw.from_profile(planner.grid, res.b).duration
                dur, rel = f"{t:>13.7f}", f"{t / t_ref - 1.0:>11.2e}"
            else:
                dur, rel = f"{'-':>13}", f"{'-':>11}"
            it = res.info.get("iterations")
            it = "" if it is None or it < 0 else str(it)
            print(f"{n:>6} {name:<13}{b:>10.1f}{s:>11.1f}{b + s:>11.1f}{it:>6}{dur}{rel}{viol}  "
                  f"{res.info['status'] if res.ok else res.message}")


if __name__ == "__main__":
    main()
