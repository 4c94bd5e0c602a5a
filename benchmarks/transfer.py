"""Benchmark: a robot learned once, used on new paths (robot model file, ``--model-from``).

Per robot scenario (UR5e and Panda by default): hybrid experiments on K random learning paths
(``--learn-iterations`` runs each, every path starting from the model of the ones before, so the
models for K = 1, 3, 5 are the same chain's snapshots), then, from the model of K paths, an
experiment (``--iterations`` runs, with the oracle T*) on each of ``--paths`` new random paths,
with ``planner.model_margin`` = each of ``--margins``. K = 0 is the baseline: the nominal model
(hybrid mode without a model file). Random paths are those of the sweep spec
(``ilc_sweep.spec``: ``--waypoints`` points within ``--spread`` rad of the scenario path's mean
pose, inside the position limits), learning and test paths from disjoint seeds.

Records (``--json PATH``), one per (robot, K, margin, path)::

    {"robot", "k_paths", "model_margin", "path_seed", "iteration0_max_torque_ratio",
     "iteration0_saturated_fraction", "iteration0_duration_error", "iteration1_duration_error",
     "first_within_0p5_iteration"}

A path whose experiment cannot run (no feasible plan) is recorded with ``error`` instead, and
left out of the summary. ``duration_error`` = T / T* - 1; ``first_within_0p5_iteration``: first
run with no saturated sample, torque ratio <= 1 and |T / T* - 1| <= 0.5 % (null: none). The
summary printed per (robot, K, margin): the share of paths whose iteration 0 saturates no
sample, the median |iteration 0 duration error|, the share within 0.5 % at iteration 1.

Usage: ``python benchmarks/transfer.py [--json PATH] [--robots ur5e_payload panda_urdf]
[--k 0 1 3 5] [--paths 30] [--margins 0 1] [--iterations 2] [--learn-iterations 3]
[--spread 0.8]``
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.robot_model_file import model_after, start_with
from ilc_experiment.scenario import Scenario, check_parameter_names, load_scenario
from ilc_sweep.report import feasible, within
from ilc_sweep.spec import family_paths
from robot_path.params import path_from_params


def on_path(sc: Scenario, waypoints: np.ndarray, margin: float = 0.0) -> Scenario:
    """``sc`` in hybrid mode on ``waypoints`` (rad) with ``planner.model_margin`` = margin."""
    params = dict(sc.params, **{"path.waypoints": [float(x) for x in np.ravel(waypoints)],
                                "learner.mode": "hybrid", "planner.model_margin": margin})
    check_parameter_names(params, sc.file)
    return Scenario(sc.file, params, sc.robot, path_from_params(params, sc.robot))


def random_paths(sc: Scenario, count: int, role: str, args: argparse.Namespace
                 ) -> list[tuple[int, np.ndarray]]:
    fam = {"random": {"count": count, "waypoints": args.waypoints, "spread": args.spread}}
    lim = sc.robot.limits
    return [(seed, wp) for _, seed, wp in family_paths(
        fam, 0, np.asarray(sc.path.waypoints), lim.lower, lim.upper, args.seed, sc.name,
        role=role)]


def learned_models(sc: Scenario, ks: list[int], args: argparse.Namespace) -> dict:
    """{K: model learned on the first K learning paths} (one chain)."""
    models, model = {0: None}, None
    if not ks:
        return models
    for i, (_, wp) in enumerate(random_paths(sc, max(ks), "learn", args), start=1):
        s = on_path(sc, wp)
        start = None if model is None else start_with(model, s)
        res = run_offline(s, args.learn_iterations, with_oracle=False,
                          identification=None if start is None else start.identification)
        model = model_after(s, res, model) or model
        if i in ks:
            models[i] = model
    return models


def row_error(rec, t_star: float) -> float:
    return rec.duration_s / t_star - 1.0 if t_star > 0 else float("nan")


def record(robot: str, k: int, margin: float, seed: int, res) -> dict:
    summary = res.summary
    t_star = summary.oracle.duration_s
    recs = summary.iterations
    if not recs:
        return {"robot": robot, "k_paths": k, "model_margin": margin, "path_seed": seed,
                "error": summary.stop_reason}
    rows = [{"saturated_fraction": r.saturated_fraction, "max_torque_ratio": r.max_torque_ratio,
             "duration_error": row_error(r, t_star)} for r in recs]
    return {"robot": robot, "k_paths": k, "model_margin": margin, "path_seed": seed,
            "iteration0_max_torque_ratio": recs[0].max_torque_ratio,
            "iteration0_saturated_fraction": recs[0].saturated_fraction,
            "iteration0_duration_error": rows[0]["duration_error"],
            "iteration1_duration_error": rows[1]["duration_error"] if len(rows) > 1 else None,
            "first_within_0p5_iteration": next((i for i, r in enumerate(rows)
                                                if within(r) and feasible(r)), None)}


def summarize(records: list[dict]) -> list[dict]:
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        if "error" in r:
            continue
        groups.setdefault((r["robot"], r["k_paths"], r["model_margin"]), []).append(r)
    out = []
    for (robot, k, margin), rs in groups.items():
        e0 = [abs(r["iteration0_duration_error"]) for r in rs
              if math.isfinite(r["iteration0_duration_error"])]
        e1 = [r["iteration1_duration_error"] for r in rs]
        out.append({"robot": robot, "k_paths": k, "model_margin": margin, "paths": len(rs),
                    "iteration0_unsaturated_share": sum(
                        r["iteration0_saturated_fraction"] == 0.0 for r in rs) / len(rs),
                    "iteration0_median_abs_duration_error": statistics.median(e0) if e0 else None,
                    "iteration0_median_duration_error": statistics.median(
                        r["iteration0_duration_error"] for r in rs),
                    "iteration0_median_max_torque_ratio": statistics.median(
                        r["iteration0_max_torque_ratio"] for r in rs),
                    "iteration1_within_0p5_share": sum(
                        e is not None and abs(e) <= 0.005 for e in e1) / len(rs)})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--robots", nargs="+", default=["ur5e_payload", "panda_urdf"])
    p.add_argument("--k", nargs="+", type=int, default=[0, 1, 3, 5])
    p.add_argument("--paths", type=int, default=30)
    p.add_argument("--margins", nargs="+", type=float, default=[0.0, 1.0])
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--learn-iterations", type=int, default=3)
    p.add_argument("--waypoints", type=int, default=4)
    p.add_argument("--spread", type=float, default=0.8, help="rad around the mean pose")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    records: list[dict] = []
    t0 = time.monotonic()
    for name in args.robots:
        sc = load_scenario(name)
        models = learned_models(sc, sorted(set(args.k) - {0}), args)
        print(f"{name}: learned on {max(args.k, default=0)} paths ({time.monotonic() - t0:.0f} s)",
              flush=True)
        tests = random_paths(sc, args.paths, "case", args)
        for k in sorted(set(args.k)):
            for margin in args.margins if k else [0.0]:
                for seed, wp in tests:
                    s = on_path(sc, wp, margin)
                    start = None if models[k] is None else start_with(models[k], s)
                    try:
                        res = run_offline(s, args.iterations,
                                          identification=start and start.identification,
                                          margin=start and start.margin)
                    except ValueError as e:
                        print(f"{name} K={k} path {seed}: {e}", file=sys.stderr)
                        continue
                    records.append(record(sc.robot.name, k, margin, seed, res))
                done = [r for r in records if r["robot"] == sc.robot.name
                        and r["k_paths"] == k and r["model_margin"] == margin]
                failed = sum("error" in r for r in done)
                print(json.dumps([*summarize(done), {"errors": failed}]), flush=True)
    summary = summarize(records)
    if args.json:
        args.json.write_text(json.dumps({"records": records, "summary": summary,
                                         "args": vars(args) | {"json": str(args.json)}},
                                        indent=1))
    print(f"{len(records)} records in {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
