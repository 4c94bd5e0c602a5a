"""Benchmark: the learning loop in ROS mode (three node processes) and offline, side by side.

For each scenario (default: ``ur5e_payload`` and ``planar2_payload``) in one run: the ROS mode
(``run_ros`` in a child process, so that its peak memory is its own) and then the offline mode
(``run_offline`` in this process), both for ``--iterations`` runs. Figures:

* wall time per iteration, median: ROS = reference i to reference i+1 at the runner (run i, learn
  i, plan i+1); offline = one plan + run + learn (between consecutive iteration callbacks); both
  without the first iteration, which holds each process's one-time warm-up (the learner's first
  run imports and builds its filters; offline, the first plan builds the planner); the offline
  mode runs before and after the ROS mode, and with ``--repeat R`` the two alternate (offline,
  then R times ROS + offline); the medians are over all runs (a machine's speed can drift
  within minutes); the motion duration (median reference duration) and the ratios
  ROS/motion and ROS/offline;
* ROS start-up: ``run_ros`` call (node processes, imports, discovery) to the first reference
  (the oracle is computed after it), median over the ROS runs;
* peak RSS of each node process and of the runner (``VmHWM`` / ``ru_maxrss``), MB, the largest
  over the ROS runs;
* the median breakdown of a ROS iteration (``ilc_experiment.loop_profile``): simulation stepping,
  publishing, simulator set-up, the run's other time (the simulator waiting for its publish
  thread's writes), learner, planner, waiting;
* the largest relative difference of the ROS figures from the offline ones (same scenario, seed);
* the 1-minute load average before and after the scenario (``os.getloadavg``): the machine may
  be shared, and the figures are only comparable at similar load.

Prints a table and writes ``--json PATH``: ``{"records": [{"scenario", "motion_s",
"ros_wall_per_iteration_s", "offline_wall_per_iteration_s", "peak_rss_mb": {node: MB}, ...}]}``
(plus ``ratio_to_motion``, ``ratio_to_offline``, ``startup_s``, ``breakdown_s``, ``iterations``,
``max_figure_rel_diff``, ``load_average``, ``repeats``, ``pin_cpus``, the ROS mode's
per-iteration timings but the first of each run, ``ros_iterations`` (with ``repeat``), and the
offline ones, ``offline_iterations_s``).

``--long-motion S`` adds ``planar2_payload`` slowed down (``planner.velocity_scale``) to a motion
of about S s (e.g. 60): the memory check, with every node's peak RSS next to the short runs'.

Usage: ``python benchmarks/loop.py [--json PATH] [--scenarios S ...] [--iterations 12] [--repeat 1]
[--long-motion 60] [--no-pin-cpus]``. Run it inside a private network namespace or with a private
``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from ilc_experiment.loop_profile import PARTS

FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")
PR_SET_PDEATHSIG = 1
try:  # resolved here, not in the forked child (no dlopen between fork and exec)
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _PRCTL = None


def ros_child(scenario_name: str, iterations: int, out: Path, result: Path,
              pin_cpus: bool = True) -> int:
    """The ROS mode of one scenario (child process): writes the profile and figures as JSON."""
    t_start = time.monotonic()
    from ilc_experiment.learning_loop import compute_oracle
    from ilc_experiment.loop_profile import LoopProfile
    from ilc_experiment.ros_experiment import RosOptions, default_domain_id, run_ros
    from ilc_experiment.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    rule = scenario.stop_rule(iterations)
    profile = LoopProfile(time.monotonic())
    summary = run_ros(scenario, rule, out, RosOptions(default_domain_id(), pin_cpus=pin_cpus),
                      lambda: compute_oracle(scenario)[0], print, profile)
    data = {"profile": profile.to_json(), "stop_reason": summary.stop_reason,
            "import_and_load_s": profile.started - t_start,
            "iterations": [{k: getattr(r, k) for k in ("iteration", *FIGURES)}
                           for r in summary.iterations]}
    result.write_text(json.dumps(data, indent=1))
    return 0 if len(summary.iterations) == iterations else 1


def offline(scenario_name: str, iterations: int) -> tuple[list[float], list[dict]]:
    """Wall time of each offline iteration but the first (s) and the per-iteration figures."""
    from ilc_experiment.learning_loop import run_offline
    from ilc_experiment.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    marks: list[float] = []
    t0 = time.perf_counter()
    res = run_offline(scenario, iterations, with_oracle=False,
                      on_record=lambda _r, _o: marks.append(time.perf_counter()))
    walls = [b - a for a, b in zip([t0, *marks[:-1]], marks)][1:]  # the first one builds too
    figures = [{k: getattr(r, k) for k in ("iteration", *FIGURES)} for r in res.summary.iterations]
    return walls, figures


def rel_diff(ros: list[dict], off: list[dict]) -> float:
    """Largest relative difference of the ROS figures from the offline ones."""
    worst = 0.0
    for a, b in zip(ros, off):
        for k in FIGURES:
            worst = max(worst, abs(a[k] - b[k]) / max(abs(b[k]), 1e-12))
    return worst if ros and len(ros) == len(off) else math.nan


#: planar2_payload's duration at planner.velocity_scale 0.02 (s): the velocity limits bind there,
#: so the duration goes about as 1 / velocity_scale.
PLANAR2_S_AT_0_02 = 42.5


def long_scenario(work: Path, motion_s: float) -> Path:
    """planar2_payload with ``planner.velocity_scale`` for a motion of about ``motion_s`` s."""
    import yaml
    from ilc_experiment.scenario import resolve_scenario

    tree = yaml.safe_load(resolve_scenario("planar2_payload").read_text())
    params = tree["/**"]["ros__parameters"]
    params["scenario"]["name"] = f"planar2_{motion_s:g}s"
    params["planner"]["velocity_scale"] = 0.02 * PLANAR2_S_AT_0_02 / motion_s
    # A 60 s reference has 60,000 points: building, delivering and converting it takes seconds
    # of wall time on a loaded machine, and the start delay must cover that (as on a robot).
    params["planner"]["start_delay"] = max(2.0, 0.2 * motion_s)
    path = work / f"planar2_{motion_s:g}s.yaml"
    path.write_text(yaml.safe_dump(tree))
    return path


def _die_with_parent(parent: int) -> Callable[[], None]:
    """``preexec_fn`` for the ROS child: SIGTERM when this benchmark dies (Linux
    ``prctl(PR_SET_PDEATHSIG)``; the runner stops its nodes on SIGTERM), so that a killed
    benchmark leaves no runner and no nodes behind."""
    def arm() -> None:
        if _PRCTL is not None and _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM)) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
        if os.getppid() != parent:  # the benchmark died before the signal was armed
            raise OSError("the benchmark exited while its ROS child started")
    return arm


def ros_run(scenario_name: str, iterations: int, work: Path, label: str,
            pin_cpus: bool = True, timeout_s: float = 900.0) -> dict:
    """One ROS-mode run in a child process (its own peak memory); its result JSON. After
    ``timeout_s`` the child gets SIGTERM (it stops its nodes), 30 s later SIGKILL."""
    out = work / label
    result = work / f"{label}.json"
    cmd = [sys.executable, __file__, "--ros-child", scenario_name, "--iterations",
           str(iterations), "--out", str(out), "--result", str(result),
           *([] if pin_cpus else ["--no-pin-cpus"])]
    with open(work / f"{label}.log", "w") as log, \
            subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                             preexec_fn=_die_with_parent(os.getpid())) as proc:
        try:
            code = proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.terminate()
            try:
                proc.wait(30.0)
            except subprocess.TimeoutExpired:
                proc.kill()
            raise
    if code != 0 or not result.exists():
        tail = (work / f"{label}.log").read_text()[-2000:]
        raise RuntimeError(f"ROS mode of {label} failed (exit {code}):\n{tail}")
    return json.loads(result.read_text())


def bench(scenario_name: str, iterations: int, work: Path, repeats: int = 1,
          pin_cpus: bool = True) -> dict:
    """Offline, then ``repeats`` times ROS + offline, alternately; medians over all the runs'
    iterations but each run's first."""
    label = Path(scenario_name).stem
    load_before = os.getloadavg()[0]
    off_walls, _ = offline(scenario_name, iterations)
    runs, steady = [], []
    for k in range(repeats):
        ros = ros_run(scenario_name, iterations, work, label if k == 0 else f"{label}_{k}",
                      pin_cpus)
        walls, off_figs = offline(scenario_name, iterations)
        off_walls += walls
        runs.append((ros, off_figs))
        # as offline: no warm-up iteration
        steady += [dict(it, repeat=k) for it in ros["profile"]["iterations"] if it["iteration"] > 0]
    off_wall = statistics.median(off_walls) if off_walls else math.nan
    med = {key: (statistics.median(it[key] for it in steady) if steady else math.nan)
           for key in ("wall_s", *PARTS)}
    profs = [ros["profile"] for ros, _ in runs]
    motion = statistics.median(r["duration_s"] for ros, _ in runs for r in ros["iterations"])
    rss: dict[str, float] = {}
    for prof in profs:
        for node, mb in prof["peak_rss_mb"].items():
            rss[node] = max(rss.get(node, 0.0), mb)
    return {"scenario": label, "iterations": iterations, "repeats": repeats, "pin_cpus": pin_cpus,
            "motion_s": motion,
            "ros_wall_per_iteration_s": med["wall_s"], "offline_wall_per_iteration_s": off_wall,
            "ratio_to_motion": med["wall_s"] / motion, "ratio_to_offline": med["wall_s"] / off_wall,
            "startup_s": statistics.median(p["startup_s"] for p in profs),
            "oracle_s": statistics.median(p["oracle_s"] for p in profs),
            "runner_import_and_load_s": statistics.median(ros["import_and_load_s"]
                                                          for ros, _ in runs),
            "peak_rss_mb": rss, "breakdown_s": {key: med[key] for key in PARTS},
            "max_figure_rel_diff": max(rel_diff(ros["iterations"], figs) for ros, figs in runs),
            "ros_iterations": steady, "offline_iterations_s": off_walls,
            "stop_reason": runs[-1][0]["stop_reason"],
            "load_average": [load_before, os.getloadavg()[0]]}


def table(records: list[dict]) -> str:
    head = (f"{'scenario':<16} {'motion s':>8} {'ROS s/it':>8} {'off s/it':>8} {'ROS/mot':>7} "
            f"{'ROS/off':>7} {'start s':>7} {'rel diff':>8} {'load':>9}  peak RSS MB")
    lines = [head, "-" * (len(head) + 40)]
    for r in records:
        rss = ", ".join(f"{k} {v:.0f}" for k, v in sorted(r["peak_rss_mb"].items()))
        lines.append(f"{r['scenario']:<16} {r['motion_s']:>8.3f} "
                     f"{r['ros_wall_per_iteration_s']:>8.3f} "
                     f"{r['offline_wall_per_iteration_s']:>8.3f} {r['ratio_to_motion']:>7.3f} "
                     f"{r['ratio_to_offline']:>7.2f} {r['startup_s']:>7.2f} "
                     f"{r['max_figure_rel_diff']:>8.1e} "
                     f"{r['load_average'][0]:>4.1f}-{r['load_average'][1]:<4.1f}  {rss}")
    lines += ["", "median ROS iteration breakdown, s:",
              f"{'scenario':<16} " + " ".join(f"{p[:-2]:>11}" for p in PARTS)]
    for r in records:
        lines.append(f"{r['scenario']:<16} "
                     + " ".join(f"{r['breakdown_s'][p]:>11.3f}" for p in PARTS))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, default=None, help="write the records here")
    p.add_argument("--scenarios", nargs="+", default=["ur5e_payload", "planar2_payload"])
    p.add_argument("--iterations", type=int, default=12)
    p.add_argument("--repeat", type=int, default=1, metavar="R",
                   help="R ROS runs per scenario, each followed by an offline one (medians over "
                        "all; the host's speed drifts between runs)")
    p.add_argument("--long-motion", type=float, default=0.0, metavar="S",
                   help="also run planar2_payload slowed to a motion of about S s (3 iterations)")
    p.add_argument("--no-pin-cpus", action="store_true",
                   help="ROS mode: leave the processes to the scheduler (ilc-experiment's flag)")
    p.add_argument("--ros-child", default=None, help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, default=None, help=argparse.SUPPRESS)
    p.add_argument("--result", type=Path, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.iterations < 3:
        print("loop.py: --iterations must be at least 3 (timings need consecutive references "
              "after the first iteration)",
              file=sys.stderr)
        return 2
    if args.ros_child:
        return ros_child(args.ros_child, args.iterations, args.out, args.result,
                         not args.no_pin_cpus)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with tempfile.TemporaryDirectory(prefix="ilc-loop-bench-") as tmp:
        runs = [(name, args.iterations, max(1, args.repeat)) for name in args.scenarios]
        if args.long_motion > 0:
            runs.append((str(long_scenario(Path(tmp), args.long_motion)), 3, 1))
        records, failed = [], []
        for name, iterations, repeats in runs:
            try:
                records.append(bench(name, iterations, Path(tmp), repeats,
                                     not args.no_pin_cpus))
            except RuntimeError as e:
                print(f"loop.py: {e}", file=sys.stderr)
                failed.append(name)
    print(table(records))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"records": records}, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
