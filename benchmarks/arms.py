"""Benchmark: every fixed-base arm of example-robot-data from ``ilc-scenario new`` + a payload.

For each arm and path seed, ``ilc-scenario new --robot <URDF> --payload-mass KG --seed S``
writes the scenario (gains from the model, random path, real-arm sensing, hybrid mode) and the
offline mode runs it. Per experiment: T*, iteration 0's and the last iteration's torque ratio
(max commanded |tau| / limit), the first iteration within 0.5 % of T* (feasible, RMS tracking
error <= 1/10 of iteration 0's: ``benchmarks/learning.py``'s definition), whether it meets the
hybrid learning bar (feasible from iteration 1, within 0.5 % by iteration 2) and the gains.

``--gain-scale F`` multiplies the chosen gains: the scenario must then pass the stability and
oracle checks and run without 10x saturation, or stop before iteration 0 with the check's
message (``outcome`` ``refused``).

Usage: ``python benchmarks/arms.py [--arms ur5 panda ...] [--seeds 0 1 2] [--iterations 3]
[--gain-scale 1.0] [--json PATH]``; exit code 1 unless every experiment meets the bar (scale
1) or is refused or runs below 10x saturation (other scales).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from learning import evaluate


@dataclass(frozen=True)
class Arm:
    """An arm of example-robot-data: name, ``package://`` URDF and the payload, kg."""

    name: str
    urdf: str
    payload_kg: float


_ERD = "package://example-robot-data/robots/"
ARMS = (
    Arm("ur3", _ERD + "ur_description/urdf/ur3_robot.urdf", 3.0),
    Arm("ur5", _ERD + "ur_description/urdf/ur5_robot.urdf", 3.0),
    Arm("ur10", _ERD + "ur_description/urdf/ur10_robot.urdf", 5.0),
    Arm("panda", _ERD + "panda_description/urdf/panda.urdf", 2.0),
    Arm("kinova", _ERD + "kinova_description/robots/kinova.urdf", 1.0),
    Arm("z1", _ERD + "z1_description/urdf/z1.urdf", 1.5),
    Arm("xarm7", _ERD + "xarm_description/urdf/xarm7.urdf", 1.5),
    Arm("so100", _ERD + "so_arm_description/urdf/so100.urdf", 1.0),
    Arm("so101", _ERD + "so_arm_description/urdf/so101.urdf", 0.2),
)


def write_scenario(arm: Arm, seed: int, out: Path, iterations: int) -> Path:
    """``ilc-scenario new`` for ``arm`` and path ``seed``; the file's path."""
    from ilc_experiment.scenario_new import main as scenario_new

    f = out / f"{arm.name}_seed{seed}.yaml"
    code = scenario_new(["new", "--robot", arm.urdf, "--payload-mass", str(arm.payload_kg),
                         "--seed", str(seed), "--iterations", str(iterations), "--out", str(f)])
    if code != 0:
        raise RuntimeError(f"ilc-scenario new failed for {arm.name} seed {seed}")
    return f


def run_one(arm: Arm, seed: int, out: Path, iterations: int, gain_scale: float = 1.0) -> dict:
    """One experiment's record (see the module docstring)."""
    from ilc_experiment.learning_loop import compute_oracle, oracle_problem, run_offline
    from ilc_experiment.scenario import load_scenario, preflight
    from robot_path.input_errors import one_line

    rec: dict = {"arm": arm.name, "seed": seed, "gain_scale": gain_scale}
    try:
        scenario = load_scenario(str(write_scenario(arm, seed, out, iterations)))
    except (RuntimeError, ValueError) as e:
        rec.update(outcome="error", message=one_line(e), learning_bar=False)
        return rec
    t0 = time.perf_counter()
    try:
        if gain_scale != 1.0:
            preflight(scenario)
            for k in ("controller.kp", "controller.kd"):
                scenario.params[k] = (np.asarray(scenario.params[k]) * gain_scale).tolist()
        preflight(scenario)
        oracle, data = compute_oracle(scenario)
        problem = oracle_problem(scenario, oracle, data)
        if problem:
            raise ValueError(problem)
    except ValueError as e:
        rec.update(outcome="refused", message=one_line(e),
                   kp=scenario.params.get("controller.kp"),
                   kd=scenario.params.get("controller.kd"))
        return rec
    res = run_offline(scenario, iterations, with_oracle=False)
    res.summary.oracle = oracle
    fig = evaluate(res.summary)
    recs = res.summary.iterations
    bar = (fig["first_feasible_iteration"] is not None and fig["first_feasible_iteration"] <= 1
           and fig["first_within_0p5_iteration"] is not None
           and fig["first_within_0p5_iteration"] <= 2)
    worst = max(r.max_torque_ratio for r in recs)
    rec.update(outcome="ran", t_star_s=oracle.duration_s,
               torque_ratio_0=recs[0].max_torque_ratio, torque_ratio_last=recs[-1].max_torque_ratio,
               max_torque_ratio=worst, first_within_0p5_iteration=fig["first_within_0p5_iteration"],
               first_feasible_iteration=fig["first_feasible_iteration"],
               rms_error_0_rad=recs[0].rms_tracking_error_rad,
               rms_error_last_rad=recs[-1].rms_tracking_error_rad,
               durations_s=fig["durations_s"], stop_reason=res.summary.stop_reason,
               learning_bar=bar, kp=scenario.gains.kp.tolist(), kd=scenario.gains.kd.tolist(),
               wall_time_s=time.perf_counter() - t0)
    return rec


def passed(rec: dict) -> bool:
    """Scale 1: the learning bar; other scales: refused with the message, or ran below 10x."""
    if rec["outcome"] == "error":
        return False
    if rec["gain_scale"] == 1.0:
        return rec["outcome"] == "ran" and rec["learning_bar"]
    return rec["outcome"] == "refused" or rec["max_torque_ratio"] < 10.0


def _g(xs) -> str:
    return "/".join(f"{x:.3g}" for x in xs) if xs is not None else "-"


def table(records: list[dict]) -> str:
    head = (f"{'arm':<7} {'seed':>4} {'scale':>5} {'T* [s]':>8} {'tau0/lim':>8} {'tauN/lim':>8} "
            f"{'0.5% at':>7} {'bar':>4}  gains kp | kd")
    lines = [head, "-" * len(head)]
    for r in records:
        if r["outcome"] in ("refused", "error"):
            lines.append(f"{r['arm']:<7} {r['seed']:>4} {r['gain_scale']:>5g} {r['outcome']}: "
                         f"{r['message']}")
            continue
        w = r["first_within_0p5_iteration"]
        lines.append(f"{r['arm']:<7} {r['seed']:>4} {r['gain_scale']:>5g} {r['t_star_s']:>8.4f} "
                     f"{r['torque_ratio_0']:>8.3f} {r['torque_ratio_last']:>8.3f} "
                     f"{'-' if w is None else w:>7} {'yes' if passed(r) else 'NO':>4}  "
                     f"{_g(r['kp'])} | {_g(r['kd'])}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--arms", nargs="+", default=[a.name for a in ARMS],
                   choices=[a.name for a in ARMS])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--gain-scale", nargs="+", type=float, default=[1.0])
    p.add_argument("--out", type=Path, default=Path("runs/arms"), help="scenario files")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    arms = [a for a in ARMS if a.name in args.arms]
    records = [run_one(a, s, args.out, args.iterations, g) for g in args.gain_scale
               for a in arms for s in args.seeds]
    print(table(records))
    if args.json:
        args.json.write_text(json.dumps(records, indent=2) + "\n")
    return 0 if all(passed(r) for r in records) else 1


if __name__ == "__main__":
    sys.exit(main())
