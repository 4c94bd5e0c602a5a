"""Benchmark: the overhead of ilc-sweep (Ray tasks, the table, the page) per case against
running the same cases one after the other in one process.

The spec: ``--cases`` random paths of ``--scenario`` in hybrid mode, ``--iterations`` runs each.
Measured: the cases run in this process (``ilc_sweep.cases.run_case``, wall s), then
``ilc-sweep`` as a command with a local Ray instance of 1 CPU (the same serial work: its extra
time is the overhead, Ray's start included) and of ``--cpus`` CPUs (throughput). Reported
(``--json PATH``): the wall times, the overhead per case (s and % of the in-process time), the
time the 1-CPU sweep spent outside its tasks (Ray's start and stop, worker start-up and
imports, table and page: a fixed cost) and inside them against the in-process run, the
speedup of ``--cpus`` CPUs over 1.

Usage: ``python benchmarks/sweep.py [--json PATH] [--cases 16] [--iterations 3]
[--scenario planar2_payload] [--cpus 2] [--spread 1.0]``
"""

from __future__ import annotations

import os

# A Ray task of 1 CPU runs with OMP_NUM_THREADS=1 (Ray sets it to the task's CPUs): the cases
# run here with the same, before pinocchio's OpenMP runtime starts.
os.environ["OMP_NUM_THREADS"] = "1"

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
from ilc_sweep.cases import run_case
from ilc_sweep.spec import expand, load_spec

SWEEP = Path(sys.executable).with_name("ilc-sweep")


def timed_sweep(spec: Path, out: Path, cpus: int) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([str(SWEEP), str(spec), "--out", str(out), "--cpus", str(cpus)],
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"ilc-sweep failed ({r.returncode}): {r.stderr[-2000:]}")
    return wall


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--cases", type=int, default=16)
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--scenario", default="planar2_payload")
    p.add_argument("--cpus", type=int, default=2)
    p.add_argument("--spread", type=float, default=1.0, help="rad, random paths' spread")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="ilc_sweep_bench_") as d:
        tmp = Path(d)
        spec = tmp / "spec.yaml"
        spec.write_text(json.dumps({"sweep": {
            "name": "overhead", "seed": 0, "scenarios": [args.scenario],
            "iterations": args.iterations, "modes": ["hybrid"],
            "paths": [{"random": {"count": args.cases, "waypoints": 4, "spread": args.spread}}]}}))
        cases = expand(load_spec(spec))
        t0 = time.perf_counter()
        for c in cases:
            run_case(c)
        in_process = time.perf_counter() - t0
        one = timed_sweep(spec, tmp / "one", 1)
        many = timed_sweep(spec, tmp / "many", args.cpus)
        task_s = sum(r["wall_s"] for r in pq.read_table(tmp / "one" / "placement.parquet")
                     .to_pylist())
    n = len(cases)
    per_case = in_process / n
    result = {"cases": n, "scenario": args.scenario, "iterations": args.iterations,
              "in_process_s": in_process, "sweep_1cpu_s": one,
              f"sweep_{args.cpus}cpu_s": many,
              "sweep_1cpu_task_s": task_s,
              "overhead_per_case_s": (one - in_process) / n,
              "overhead_per_case_percent": 100.0 * (one - in_process) / in_process,
              "overhead_in_tasks_percent": 100.0 * (task_s - in_process) / in_process,
              "outside_tasks_s": one - task_s,
              "case_s": per_case, "speedup": one / many}
    print(json.dumps(result, indent=1))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
