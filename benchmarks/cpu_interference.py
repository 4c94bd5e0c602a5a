"""Benchmark: how much a stage of the loop slows down when it starts cold or shares the machine.

The ROS loop runs its stages (run, learn, plan) in separate processes that wait for each other;
the offline mode runs them back to back in one process. This measures, on this machine, the
default scenario's plan (``IterationPlanner.plan``, iteration 1, wall s, medians of
``--repeats``):

* ``back_to_back``: one plan right after the other;
* ``after_sleep``: each plan after ``--gap`` s of sleep (the process waited for the others);
* ``after_other_code``: each plan after ``--gap`` s of a Python busy loop in the same process;
* ``pinned``: back to back, this process pinned to the first CPU (Linux, two CPUs or more);
* ``pinned_other_cpu_busy``: the same while a Python busy loop runs pinned to the second CPU.

Prints a table and the ratios to ``back_to_back``; ``--json PATH`` writes
``{"gap_s", "repeats", "plan_s": {case: s}, "ratio": {case: x}}``.

Usage: ``python benchmarks/cpu_interference.py [--repeats 12] [--gap 0.2] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=12)
    p.add_argument("--gap", type=float, default=0.2, help="s of sleep or other code per plan")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)

    from ilc_experiment.scenario import load_scenario
    from topt_planner.iteration_planner import IterationPlanner, safe_start_from_params
    from topt_planner.planner_params import planner_settings_from_params

    scenario = load_scenario("ur5e_payload")
    planner = IterationPlanner(scenario.robot, scenario.path,
                               planner_settings_from_params(scenario.params),
                               safe_start_from_params(scenario.params))
    planner.plan(0, None, None)  # builds the problem

    def timed(before) -> float:
        out = []
        for _ in range(args.repeats):
            before()
            t0 = time.perf_counter()
            planner.plan(1, None, None)
            out.append(time.perf_counter() - t0)
        return statistics.median(out)

    def busy() -> None:
        end = time.perf_counter() + args.gap
        while time.perf_counter() < end:
            pass

    cases = {"back_to_back": timed(lambda: None),
             "after_sleep": timed(lambda: time.sleep(args.gap)),
             "after_other_code": timed(busy)}
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cpus) >= 2:
        os.sched_setaffinity(0, {cpus[0]})
        hog = None
        try:
            cases["pinned"] = timed(lambda: None)
            hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            os.sched_setaffinity(hog.pid, {cpus[1]})
            time.sleep(0.2)
            cases["pinned_other_cpu_busy"] = timed(lambda: None)
        finally:
            if hog is not None:
                hog.kill()
                hog.wait()
            os.sched_setaffinity(0, set(cpus))
    base = cases["back_to_back"]
    ratio = {k: v / base for k, v in cases.items()}
    width = max(len(k) for k in cases)
    print(f"{'case':<{width}} {'plan ms':>8} {'ratio':>6}")
    for k, v in cases.items():
        print(f"{k:<{width}} {v * 1e3:>8.1f} {ratio[k]:>6.2f}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"gap_s": args.gap, "repeats": args.repeats,
                                         "plan_s": cases, "ratio": ratio}, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
