"""``ilc-experiment``: the learning experiment, with ROS nodes (default) or offline.

    ilc-experiment [--mode ros|offline] [--scenario FILE|NAME] [--iterations K] [--out DIR]
                   [--no-video] [--video-size WxH] [--video-fps F] [--video-budget S]
                   [--no-respawn] [--retry-timeout S] [--resume DIR]
                   [--model-from FILE_OR_DIR ...]
                   [--robot sim|external] [--yes] [--robot-timeout S]

Writes ``DIR/summary.json``, ``DIR/table.txt``, ``DIR/convergence.png`` (duration and tracking
error per iteration with the oracle T*), ``DIR/torque.png`` (worst joint's torque vs its limit,
iteration 0 and the last), ``DIR/report.html`` (everything in one self-contained page, with
the motion of iteration 0 beside the last one: ``DIR/motion.webp``, ``DIR/filmstrip.png``); in
ROS mode also ``DIR/bags/run_XXX.mcap`` (one ROS 2 MCAP per run)
and ``DIR/logs/<node>.log``. In hybrid mode (offline) also ``DIR/robot_model.yaml``
(``ilc_experiment.robot_model_file``), which ``--model-from`` starts a later experiment from.

Before any process, oracle or plan the whole scenario is checked (``scenario.preflight``:
parameter names and types, payload bodies, the gains' stability at the controller rate, plant,
sensing, learner, planner, a feasible nominal plan); the controller gains (given, or designed
from the model: ``robot_path.gains``) are printed and written into summary.json. Then the
oracle's plan is run on the plant: if the controller cannot follow even that plan (more than
2 % over a torque limit, or saturated) the experiment stops before iteration 0. Either failure
is one line on stderr and exit code 2.

``--robot external`` commands a robot on the ROS graph instead of the simulator (ROS mode: the
learner, the planner and the recorder only; :mod:`ilc_experiment.ros_experiment`). Safe start is
then on unless the scenario sets ``experiment.safe_start``; before the first motion the runner
shows it and asks once (``--yes`` skips the question; without a terminal and without ``--yes`` it
refuses to start: one line, exit code 2). No robot within ``--robot-timeout`` s, or a refusal,
is one line and exit code 2 as well.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from robot_path.approach import ApproachError
from robot_path.input_errors import INPUT_ERRORS, report_input_error

from ilc_experiment.external_robot import NoRobotError, external_defaults
from ilc_experiment.learning_loop import compute_oracle, oracle_problem, run_offline
from ilc_experiment.motion import clip_from_run
from ilc_experiment.motion_consent import ConsentRefusedError
from ilc_experiment.render import add_video_arguments, video_options
from ilc_experiment.report import torque_trace, write_report
from ilc_experiment.scenario import load_scenario, preflight
from ilc_experiment.stop_decision import exit_code
from ilc_experiment.summary import ExperimentSummary, progress_line, table


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="ilc-experiment", description=__doc__.split("\n")[0])
    p.add_argument("--mode", choices=("ros", "offline"), default="ros",
                   help="three ROS node processes (default) or the pure-Python loop")
    p.add_argument("--scenario", default=None,
                   help="scenario params file or shipped name (default: ur5e_payload)")
    p.add_argument("--iterations", type=int, default=None,
                   help="number of runs (default: the scenario's experiment.iterations)")
    p.add_argument("--out", type=Path, default=Path("runs/latest"), help="output directory")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (ROS mode)")
    p.add_argument("--realtime-factor", type=float, default=0.0,
                   help="pace the simulator at this multiple of real time (0: fast as possible)")
    p.add_argument("--no-oracle", action="store_true", help="skip the oracle T*")
    add_video_arguments(p)
    p.add_argument("--no-respawn", action="store_true",
                   help="stop when a node dies (default: start it again, same parameters)")
    p.add_argument("--retry-timeout", type=float, default=10.0, metavar="S",
                   help="wall s after a run's expected end before the planner repeats it")
    p.add_argument("--learner-nice", type=int, default=None, metavar="N",
                   help="run the learner N steps of CPU priority (nice) below the other nodes, "
                        "so that its intake of joint states yields to the simulator (0: none; "
                        "default 0, or 10 with --no-pin-cpus or one CPU)")
    p.add_argument("--no-pin-cpus", action="store_true",
                   help="leave the processes to the scheduler (default, with 2 CPUs or more: "
                        "the simulator alone on the first CPU while a run goes)")
    p.add_argument("--resume", type=Path, default=None, metavar="DIR",
                   help="continue the stopped ROS experiment in DIR from its recordings")
    p.add_argument("--model-from", nargs="+", default=None, metavar="FILE_OR_DIR",
                   help="start from robot model file(s) (merged): iteration 0 plans with the "
                        "identified parameters, the identification goes on from their data")
    p.add_argument("--robot", choices=("sim", "external"), default="sim",
                   help="the simulator (default), or a robot on the ROS graph (its joint_states "
                        "and trajectory controller; ROS mode, no simulator started)")
    p.add_argument("--yes", action="store_true",
                   help="external robot: move it without asking")
    p.add_argument("--robot-timeout", type=float, default=60.0, metavar="S",
                   help="external robot: wall s to wait for it (default 60)")
    args = p.parse_args(argv)
    args.video = video_options(p, args)
    if args.robot == "external" and args.mode != "ros":
        p.error("--robot external needs --mode ros")
    if args.learner_nice is not None and not 0 <= args.learner_nice <= 19:
        p.error(f"--learner-nice must be in 0..19, got {args.learner_nice}")
    if not args.retry_timeout >= 0.0:
        p.error(f"--retry-timeout must be >= 0 s (0: never repeat a run), got {args.retry_timeout}")
    if args.resume is not None:
        if args.mode != "ros":
            p.error("--resume needs --mode ros")
        args.out = args.resume
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    external = args.robot == "external"
    if external and not args.yes and not sys.stdin.isatty():
        print("ilc-experiment: the robot would move, but there is no terminal to ask on: run "
              "in a terminal, or pass --yes", file=sys.stderr)
        return 2
    try:  # bad input: one line on stderr, exit 2
        scenario = load_scenario(args.scenario)
        if external:
            scenario.params.update(external_defaults(scenario.params))
        rule = scenario.stop_rule(args.iterations)
        preflight(scenario)
        start = None
        if args.model_from:
            from ilc_experiment.robot_model_file import start_from

            if args.mode != "offline":
                raise ValueError("--model-from needs --mode offline (the ROS nodes do not take "
                                 "a robot model file yet)")
            start = start_from(args.model_from, scenario)
        out: Path = args.out
        out.mkdir(parents=True, exist_ok=True)
    except INPUT_ERRORS as e:
        return report_input_error("ilc-experiment", e)
    print(scenario.gains.line(), flush=True)
    for w in scenario.gains.warnings:  # stdout: stderr carries the one line of an error
        print(f"warning: {w}", flush=True)
    done = []
    if args.resume is not None:
        from ilc_experiment.resume import resume_point
        from ilc_experiment.ros_experiment import state_dir

        try:
            point = resume_point(out, state_dir(out))
        except ValueError as e:
            print(f"ilc-experiment: {e}", file=sys.stderr)
            return 2
        done = point.iterations
        print(f"resuming {out}: {len(done)} iteration(s) recorded, planning after iteration "
              f"{point.last_correction}, clock at {point.sim_time_s:.3f} s", flush=True)
    stale = [p for p in (out / "bags").glob("*.mcap*")] if (out / "bags").is_dir() else []
    stale += [p for p in (out / "state").glob("*")] if (out / "state").is_dir() else []
    if stale and args.resume is None:
        # DIR holds one experiment: recordings of an earlier one would mix into its report.
        print(f"removing {len(stale)} recording(s)/state file(s) of a previous experiment in "
              f"{out}")
        for p in stale:
            p.unlink()
    print(f"scenario '{scenario.name}' ({scenario.file}), robot '{scenario.robot.name}', "
          f"{rule.max_iterations} iteration(s), mode {args.mode}, output {out}", flush=True)
    if external:
        safe = "on" if scenario.params["experiment.safe_start"] else "off"
        print(f"external robot: safe start {safe} (experiment.safe_start)", flush=True)
    t0 = time.monotonic()

    def echo(line: str) -> None:
        print(line, flush=True)

    oracle = None
    if not args.no_oracle:  # before iteration 0: can the controller follow the true plan?
        oracle, oracle_run = compute_oracle(scenario)
        problem = oracle_problem(scenario, oracle, oracle_run)
        if problem:
            print(f"ilc-experiment: {scenario.file}: {problem}", file=sys.stderr, flush=True)
            return 2
        echo(f"oracle (planner with the true plant's model): T* = {oracle.duration_s:.4f} s, "
             f"max torque ratio on the plant {oracle.max_torque_ratio:.3f}")

    def oracle_now():
        """The oracle T* computed before iteration 0 (None with --no-oracle)."""
        return oracle

    traces, clips = [], []
    limits = scenario.robot.limits.effort
    if args.mode == "offline":
        oracle = oracle_now()
        res = run_offline(scenario, rule.max_iterations,
                          on_record=lambda r, o: echo(progress_line(r, o)), with_oracle=False,
                          identification=None if start is None else start.identification,
                          margin=None if start is None else start.margin)
        from ilc_experiment.robot_model_file import write_after

        model_file = write_after(out, scenario, res, start)
        if model_file is not None:
            echo(f"wrote robot model {model_file}")
        summary: ExperimentSummary = res.summary
        summary.oracle = oracle
        if res.runs:
            first, last = min(res.runs), max(res.runs)
            for i in sorted({first, last}):
                rd = res.runs[i]
                traces.append(torque_trace(f"iteration {i}", rd.reference, rd.run))
                clips.append(clip_from_run(f"iteration {i}", rd.run, limits))
    else:
        from ilc_experiment.bag_report import clips_of, first_and_last_runs, traces_of
        from ilc_experiment.ros_experiment import RosOptions, default_domain_id, run_ros

        opts = RosOptions(args.domain_id if args.domain_id is not None else default_domain_id(),
                          args.realtime_factor, respawn=not args.no_respawn,
                          retry_timeout_s=args.retry_timeout, learner_nice=args.learner_nice,
                          pin_cpus=not args.no_pin_cpus, robot=args.robot, yes=args.yes,
                          robot_timeout_s=args.robot_timeout)
        print(f"ROS_DOMAIN_ID={opts.domain_id}", flush=True)
        # The oracle is computed on a thread once the first reference is out.
        try:
            summary = run_ros(scenario, rule, out, opts, oracle_now, echo, done=done)
        except (ConsentRefusedError, NoRobotError, ApproachError) as e:
            print(f"ilc-experiment: {e}", file=sys.stderr, flush=True)
            return 2
        if summary.iterations:
            runs = first_and_last_runs(out / "bags", [r.iteration for r in summary.iterations])
            traces, clips = traces_of(runs), clips_of(runs, limits)
    summary.gains = scenario.gains.as_dict()
    files = write_report(out, summary, traces, scenario.robot.joint_names, limits,
                         clips=clips, video=args.video)
    print(table(summary))
    print(f"stopped: {summary.stop_reason} after {time.monotonic() - t0:.1f} s")
    print("wrote " + ", ".join(str(f) for f in files))
    return exit_code(summary.stop)


if __name__ == "__main__":
    sys.exit(main())
