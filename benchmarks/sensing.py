"""Benchmark of realistic joint_states: cost of the sensing stream and of learning from it.

For each scenario, iteration 0 is planned and executed on its MuJoCo true plant once; then, over
``--runs`` runs (medians): the plant execution (``Execution.advance``), the sensing stream of the
run (``SensorStream.run``: decimation, drops, jitter, delay, scale, bias, encoder) and one
learning step (``ModelCorrectionLearner.learn``) on the sensed run and on the plain
controller-rate run. Prints a table and, with ``--json PATH``, writes the figures as JSON.

Usage: ``python benchmarks/sensing.py [--runs 7] [--json PATH] [--scenarios ...]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from ilc_experiment.scenario import load_scenario
from ilc_learner.learner_params import learner_from_params
from robot_path.reference import JointReference
from robot_sim.sim_params import plant_from_params, run_seed, sensor_stream, settle_time
from topt_planner.planner import TimeOptimalPlanner
from topt_planner.planner_params import planner_settings_from_params


def _median_ms(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def measure(name: str, runs: int) -> dict:
    sc = load_scenario(name)
    p, robot = sc.params, sc.robot
    plan = TimeOptimalPlanner(robot, sc.path, planner_settings_from_params(p)).plan(None)
    ref = JointReference.from_samples(robot.joint_names, plan.trajectory)
    plant = plant_from_params(p, robot)
    learner = learner_from_params(p, robot, sc.path)

    def execute():
        plant.reseed(run_seed(p, 0))
        ex = plant.start(ref, settle_time(p))
        ex.advance()
        return ex

    ex = execute()
    plain = ex.result()
    sensed = sensor_stream(p, ex, 0).run(ex)
    return {
        "scenario": name,
        "controller_samples": int(plain.t.size),
        "published_samples": int(sensed.t.size),
        "execute_ms": _median_ms(execute, runs),
        "sensing_ms": _median_ms(lambda: sensor_stream(p, ex, 0).run(ex), runs),
        "learn_sensed_ms": _median_ms(lambda: learner.learn(sensed, ref, None, 0), runs),
        "learn_plain_ms": _median_ms(lambda: learner.learn(plain, ref, None, 0), runs),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs per median")
    parser.add_argument("--json", default=None, help="write the figures to this JSON file")
    parser.add_argument("--scenarios", nargs="+",
                        default=["ur5e_payload", "ur5_urdf", "panda_urdf"])
    args = parser.parse_args()
    rows = [measure(s, args.runs) for s in args.scenarios]
    print(f"sensing and learning step, medians of {args.runs} runs (wall ms)")
    head = (f"{'scenario':<14}{'ctrl samples':>13}{'published':>10}{'execute':>10}"
            f"{'sensing':>9}{'learn sensed':>14}{'learn plain':>13}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['scenario']:<14}{r['controller_samples']:>13}{r['published_samples']:>10}"
              f"{r['execute_ms']:>10.1f}{r['sensing_ms']:>9.2f}{r['learn_sensed_ms']:>14.2f}"
              f"{r['learn_plain_ms']:>13.2f}")
    print(json.dumps(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
