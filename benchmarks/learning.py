"""Benchmark: the learning loop, every shipped scenario x learner mode x safe start x objective.

For each combination the offline mode (same figures as the ROS mode, see
``tests/test_ros_inprocess.py``) runs ``--iterations`` runs and the benchmark reports, per
experiment:

- ``first_feasible_iteration``: first run with max commanded torque / limit <= 1 and no saturated
  sample;
- ``first_within_0p5_iteration``: first feasible run whose RMS tracking error is <= 1/10 of
  iteration 0's and whose duration is within 0.5 % of the oracle's T*;
- ``first_within_2_iteration``: the same with 2 % (the paper's method's bar);
- ``max_saturated_fraction`` and ``max_following_error_rad``: maxima over every run;
- ``final_duration_error``: last duration / T* - 1;

``null`` where never reached. An experiment that cannot run (e.g. hybrid on a robot without
the payload body) is reported with ``error`` and null figures, and the exit code is 1.
Scenarios are discovered in the shipped config directory; the objective dimension is
``squared`` plus ``paper`` when the learner declares ``learner.objective``.

Usage: ``python benchmarks/learning.py [--json PATH] [--plot PATH] [--iterations 6]
[--scenarios NAME ...] [--modes alpha hybrid] [--safe-start off on] [--objectives ...]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import config_dir, load_scenario
from ilc_experiment.summary import ExperimentSummary
from ilc_learner.learner_params import LEARNER_PARAMS


def default_objectives() -> list[str]:
    """``squared``, plus ``paper`` when the learner declares ``learner.objective``."""
    declared = any(s.name == "learner.objective" for s in LEARNER_PARAMS)
    return ["squared", "paper"] if declared else ["squared"]


def first(flags: list[bool]) -> int | None:
    return next((i for i, f in enumerate(flags) if f), None)


def evaluate(summary: ExperimentSummary) -> dict:
    """The figures of one experiment (see the module docstring)."""
    recs = summary.iterations
    t_star = summary.oracle.duration_s if summary.oracle else float("nan")
    if not recs:
        return {"first_feasible_iteration": None, "first_within_0p5_iteration": None,
                "first_within_2_iteration": None, "max_saturated_fraction": None,
                "max_following_error_rad": None, "final_duration_error": None,
                "oracle_duration_s": t_star, "iterations": 0}
    rms0 = recs[0].rms_tracking_error_rad
    feasible = [r.max_torque_ratio <= 1.0 and r.saturated_fraction == 0.0 for r in recs]

    def within(tol: float) -> list[bool]:
        return [f and r.rms_tracking_error_rad <= rms0 / 10.0
                and abs(r.duration_s / t_star - 1.0) <= tol for f, r in zip(feasible, recs)]

    return {
        "first_feasible_iteration": first(feasible),
        "first_within_0p5_iteration": first(within(0.005)),
        "first_within_2_iteration": first(within(0.02)),
        "max_saturated_fraction": max(r.saturated_fraction for r in recs),
        "max_following_error_rad": max(r.max_tracking_error_rad for r in recs),
        "final_duration_error": recs[-1].duration_s / t_star - 1.0,
        "oracle_duration_s": t_star,
        "iterations": len(recs),
        "durations_s": [r.duration_s for r in recs],
        "max_torque_ratios": [r.max_torque_ratio for r in recs],
        "saturated_fractions": [r.saturated_fraction for r in recs],
        "stop_reason": summary.stop_reason,
    }


def goal(rec: dict) -> str:
    """Whether the bar holds for this record: hybrid feasible from iteration 1 and
    within 0.5 % by 2; with safe start also max saturation <= 1 %, following error <= 0.05 rad
    and within 0.5 % by 3; alpha: within 2 % by iteration 5."""
    def le(v, bound) -> bool:
        return v is not None and v <= bound

    if rec["mode"] == "alpha":
        ok = le(rec["first_within_2_iteration"], 5)
    elif rec["safe_start"]:
        ok = (le(rec["max_saturated_fraction"], 0.01) and le(rec["max_following_error_rad"], 0.05)
              and le(rec["first_within_0p5_iteration"], 3))
    else:
        ok = le(rec["first_feasible_iteration"], 1) and le(rec["first_within_0p5_iteration"], 2)
    return "yes" if ok else "no"


def run(scenario_name: str, mode: str, safe_start: bool, objective: str,
        iterations: int) -> dict:
    scenario = load_scenario(scenario_name)
    p = scenario.params
    p["learner.mode"] = mode
    p["experiment.safe_start"] = safe_start
    if any(s.name == "learner.objective" for s in LEARNER_PARAMS):
        p["learner.objective"] = objective
    elif objective != "squared":
        raise SystemExit(f"objective '{objective}': the learner does not declare "
                         "learner.objective")
    t0 = time.perf_counter()
    res = run_offline(scenario, iterations)
    rec = {"scenario": scenario.name, "mode": mode, "safe_start": safe_start,
           "objective": objective, **evaluate(res.summary),
           "wall_time_s": time.perf_counter() - t0}
    rec["goal_met"] = goal(rec)
    return rec


def _fmt(v, spec: str) -> str:
    if v is None:
        return "null"
    if isinstance(v, float) and not math.isfinite(v):
        return "nan"
    return format(v, spec)


def table(records: list[dict]) -> str:
    head = (f"{'scenario':<18} {'mode':<7} {'safe':<5} {'objective':<9} {'feas':>5} "
            f"{'0.5%':>5} {'2%':>4} {'max sat %':>9} {'max e rad':>9} {'final dT/T*':>11} "
            f"{'goal':>4} {'wall s':>7}")
    lines = [head, "-" * len(head)]
    for r in records:
        sat = None if r["max_saturated_fraction"] is None else 100 * r["max_saturated_fraction"]
        lines.append(
            f"{r['scenario']:<18} {r['mode']:<7} {'on' if r['safe_start'] else 'off':<5} "
            f"{r['objective']:<9} {_fmt(r['first_feasible_iteration'], 'd'):>5} "
            f"{_fmt(r['first_within_0p5_iteration'], 'd'):>5} "
            f"{_fmt(r['first_within_2_iteration'], 'd'):>4} {_fmt(sat, '.2f'):>9} "
            f"{_fmt(r['max_following_error_rad'], '.4f'):>9} "
            f"{_fmt(r['final_duration_error'], '+.5f'):>11} {r['goal_met']:>4} "
            f"{r['wall_time_s']:>7.1f}")
    return "\n".join(lines)


def plot(records: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({r["scenario"] for r in records})
    fig, axes = plt.subplots(2, len(scenarios), figsize=(6 * len(scenarios), 7), squeeze=False)
    for c, name in enumerate(scenarios):
        for r in (r for r in records if r["scenario"] == name and r["iterations"]):
            label = (f"{r['mode']}, safe start {'on' if r['safe_start'] else 'off'}, "
                     f"{r['objective']}")
            t_star = r["oracle_duration_s"]
            err = [abs(d / t_star - 1.0) for d in r["durations_s"]]
            axes[0][c].semilogy(range(len(err)), [max(e, 1e-6) for e in err], "o-", label=label)
            axes[1][c].plot(range(len(err)), r["max_torque_ratios"], "o-", label=label)
        axes[0][c].axhline(0.005, color="k", ls="--", lw=0.8)
        axes[0][c].set_title(name)
        axes[0][c].set_ylabel("|T / T* - 1|")
        axes[1][c].axhline(1.0, color="k", ls="--", lw=0.8)
        axes[1][c].set_ylabel("max commanded torque / limit")
        axes[1][c].set_xlabel("iteration")
        axes[0][c].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    shipped = sorted(p.stem for p in config_dir().glob("*.yaml"))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=Path, default=None, help="write the records here")
    ap.add_argument("--plot", type=Path, default=None,
                    help="write the plot here (default: beside --json, .png)")
    ap.add_argument("--iterations", type=int, default=6, help="runs per experiment")
    ap.add_argument("--scenarios", nargs="+", default=shipped, help=f"default: {shipped}")
    ap.add_argument("--modes", nargs="+", default=["alpha", "hybrid"],
                    choices=["alpha", "hybrid"])
    ap.add_argument("--safe-start", nargs="+", default=["off", "on"], choices=["off", "on"])
    ap.add_argument("--objectives", nargs="+", default=default_objectives())
    args = ap.parse_args(argv)
    if args.iterations < 1:
        print("learning.py: --iterations must be >= 1", file=sys.stderr)
        return 2
    records: list[dict] = []
    failed: list[dict] = []
    for name in args.scenarios:
        for mode in args.modes:
            for safe in args.safe_start:
                for objective in args.objectives:
                    try:
                        rec = run(name, mode, safe == "on", objective, args.iterations)
                    except FileNotFoundError as e:
                        print(f"learning.py: {e}", file=sys.stderr)
                        return 2
                    except ValueError as e:  # e.g. no payload body for hybrid: go on
                        print(f"learning.py: {name} {mode} safe start {safe} {objective}: {e}",
                              file=sys.stderr)
                        rec = {"scenario": name, "mode": mode, "safe_start": safe == "on",
                               "objective": objective, **evaluate(ExperimentSummary()),
                               "wall_time_s": 0.0, "error": str(e), "goal_met": "no"}
                        failed.append(rec)
                    records.append(rec)
                    print(f"{name} {mode} safe start {safe} {objective}: "
                          f"{rec['wall_time_s']:.1f} s", flush=True)
    print(table(records))
    out = {"records": records}
    print(json.dumps({"records": [{k: r[k] for k in (
        "scenario", "mode", "safe_start", "objective", "first_feasible_iteration",
        "first_within_0p5_iteration", "max_saturated_fraction", "max_following_error_rad",
        "final_duration_error")} for r in records]}, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"wrote {args.json}")
    plot_path = args.plot or (args.json.with_suffix(".png") if args.json else None)
    if plot_path:
        plot(records, plot_path)
        print(f"wrote {plot_path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
