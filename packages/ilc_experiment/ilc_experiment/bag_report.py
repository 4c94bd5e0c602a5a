"""Rebuild an experiment's results from its MCAP files alone (``ilc-report BAG_DIR``).

Per-iteration figures come from the ``/diagnostics`` recorded in each run file (the same
:class:`DiagnosticsCollector` as the live runner); torque traces from the recorded reference
(feed-forward) and ``joint_states`` (applied torque) of the run. The scenario parameters and the
oracle come from the ``ilc_run`` metadata record (:func:`recording_metadata` gives the values the
runner passes to the recorder).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from ilc_learner.run_assembly import assemble_run, select_run_samples
from ilc_recording.bag_io import BagError, BagReader
from ilc_ros_common.conversions import msg_to_reference
from ilc_ros_common.conversions import time_to_seconds as stamp_s
from ilc_ros_common.correction_msg import (
    LEGACY_IDENTIFIED_TOPIC,
    LEGACY_TYPE,
    MODEL_CORRECTION_TYPE,
    LegacyJoin,
    msg_stamp_s,
    msg_to_model_correction,
)
from ilc_ros_common.run_identity import tagged_approach
from ilc_ros_common.topics import (
    CORRECTION_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    TRAJECTORY_TOPIC,
)
from robot_path.input_errors import EXIT_INPUT, INPUT_ERRORS, report_input_error
from robot_path.measured_run import MeasuredRun
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricError
from robot_path.path_correction import CorrectionError
from robot_path.reference import JointReference
from robot_path.stamps import from_ns

from ilc_experiment.convergence import StopRule
from ilc_experiment.diagnostics_collector import DiagnosticsCollector
from ilc_experiment.motion import MotionClip, clip_from_run
from ilc_experiment.plots import TorqueTrace
from ilc_experiment.report import torque_trace
from ilc_experiment.stop_decision import StopDecision, StopKind
from ilc_experiment.summary import ExperimentSummary, OracleRecord, json_default

SCENARIO_PARAMS_KEY = "scenario_params"
ORACLE_DURATION_KEY = "oracle_duration_s"
ORACLE_TORQUE_KEY = "oracle_max_torque_ratio"
STOP_RULE_KEY = "stop_rule"


def recording_metadata(scenario_params: Mapping[str, Any],
                       oracle: OracleRecord | None,
                       rule: StopRule | None = None) -> dict[str, str]:
    """Extra ``ilc_run`` metadata values the report is rebuilt from: the flat scenario
    parameters as JSON, the experiment's stop rule as JSON and, if given, the oracle's duration
    (s) and torque ratio (floats as ``repr``, so they read back exactly)."""
    out = {SCENARIO_PARAMS_KEY: json.dumps(dict(scenario_params), sort_keys=True,
                                           default=json_default)}
    if rule is not None:
        out[STOP_RULE_KEY] = json.dumps(asdict(rule), sort_keys=True)
    if oracle is not None:
        out[ORACLE_DURATION_KEY] = repr(float(oracle.duration_s))
        out[ORACLE_TORQUE_KEY] = repr(float(oracle.max_torque_ratio))
    return out


@dataclass(kw_only=True)
class RecordedRun:
    """One run read back from its MCAP file."""

    iteration: int
    reference: JointReference
    start_s: float
    run: MeasuredRun
    correction: ModelCorrection | None
    metadata: dict[str, str]


@dataclass(frozen=True)
class RecordedCorrection:
    """One learning step read from a recording: its log time (ns), the step and when it was
    learned (s: the message's ``header.stamp``; the log time for the older form, which has
    none)."""

    log_time_ns: int
    correction: ModelCorrection
    stamp_s: float


def _topic(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def recorded_corrections(bag: BagReader) -> Iterator[RecordedCorrection]:
    """The learning steps on the correction topic of ``bag`` in log-time order, in the current
    or the older two-topic form (:mod:`ilc_ros_common.correction_msg`; an older-form alpha gets
    the identification of its iteration recorded before it). Raises BagError naming the file
    and the message when one does not decode."""
    topic = _topic(CORRECTION_TOPIC)
    if topic not in bag.topics:
        return
    type_name = bag.topics[topic].type_name
    if type_name not in (MODEL_CORRECTION_TYPE, LEGACY_TYPE):
        raise BagError(f"{bag.path}: '{topic}' is recorded as {type_name}, neither "
                       f"{MODEL_CORRECTION_TYPE} nor the older {LEGACY_TYPE}")
    join = LegacyJoin() if type_name == LEGACY_TYPE else None
    topics = [topic]
    if join is not None and LEGACY_IDENTIFIED_TOPIC in bag.topics:
        topics.append(LEGACY_IDENTIFIED_TOPIC)
    for m in bag.messages(topics):
        try:
            if join is None:
                yield RecordedCorrection(m.log_time_ns, msg_to_model_correction(m.message),
                                         msg_stamp_s(m.message))
            elif (step := join.take(m.topic, m.message)) is not None:
                yield RecordedCorrection(m.log_time_ns, step, float(from_ns(m.log_time_ns)))
        except (CorrectionError, ParametricError) as exc:
            raise BagError(f"{bag.path}: the message on '{m.topic}' at {m.log_time_ns} ns is "
                           f"not a valid learning step: {exc}") from None


def run_files(bag_dir: Path) -> list[Path]:
    """Finished run files of an experiment, in iteration order."""
    return sorted(Path(bag_dir).glob("run_*.mcap"))


def run_file(bag_dir: Path, iteration: int) -> Path | None:
    """The file of ``iteration``'s run: the complete one when the run was repeated
    (``run_XXX.mcap``, ``run_XXX_1.mcap``, ...; the newest complete, else ``run_XXX.mcap``)."""
    first = Path(bag_dir) / f"run_{iteration:03d}.mcap"
    repeats = sorted(Path(bag_dir).glob(f"run_{iteration:03d}_*.mcap"),
                     key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    tries = [first, *repeats]
    complete = []
    for path in tries:
        if path.is_file():
            try:
                with BagReader(path) as bag:
                    if (bag.metadata_record() or {}).get("complete") == "true":
                        complete.append(path)
            except BagError:  # unreadable: not the complete one (read_run says why)
                continue
    if complete:
        return complete[-1]
    return first if first.is_file() else None


def read_run(path: Path, post_roll: float = 0.0) -> RecordedRun:
    """Reference, its joint states (selected and assembled by the learner's own functions,
    with ``post_roll`` s after the end) and learning step (the last recorded, either recording
    form). Raises ValueError for a file without a reference or usable joint states."""
    ref = None
    start = 0.0
    rows = []
    corr = None
    with BagReader(path) as bag:
        meta = bag.metadata_record() or {}
        for m in bag.messages([_topic(TRAJECTORY_TOPIC), _topic(JOINT_STATES_TOPIC)]):
            if m.topic == _topic(TRAJECTORY_TOPIC):
                if tagged_approach(m.message.header.frame_id) is not None:
                    continue  # an approach move: recorded beside the run, not the run
                ref = msg_to_reference(m.message)
                start = stamp_s(m.message.header.stamp)
            else:
                js = m.message
                rows.append((stamp_s(js.header.stamp), js.position, js.velocity, js.effort))
        for rec in recorded_corrections(bag):
            corr = rec.correction
    if ref is None:
        raise ValueError(f"{path}: no reference recorded")
    stamps = np.array(sorted(r[0] for r in rows))
    dt = float(np.median(np.diff(stamps))) if stamps.size > 1 else 1e-3
    selected = select_run_samples(rows, start, ref.duration, post_roll, dt)
    run = assemble_run(selected, ref.joint_names, start, ref.duration)
    it = int(meta.get("iteration", corr.iteration if corr else -1))
    return RecordedRun(iteration=it, reference=ref, start_s=start, run=run, correction=corr,
                       metadata=meta)


def _read_usable(bag_dir: Path, iteration: int) -> RecordedRun | None:
    path = run_file(bag_dir, iteration)
    if path is None:
        return None
    try:
        return read_run(path)
    except (ValueError, BagError) as e:
        print(f"no torque trace for iteration {iteration}: {e}", file=sys.stderr)
        return None


def first_and_last_runs(bag_dir: Path, iterations: list[int]) -> list[RecordedRun]:
    """The run files of the first and the last of ``iterations`` read back. A missing or
    unusable file (a line on stderr says why) is replaced by the nearest usable one toward the
    other end, so that the report can still compare the first and the last run it has."""
    its = sorted(set(iterations))
    first = None
    for it in its:
        first = _read_usable(bag_dir, it)
        if first is not None:
            break
    if first is None:
        return []
    last = None
    for it in reversed(its):
        if it <= first.iteration:
            break
        last = _read_usable(bag_dir, it)
        if last is not None:
            if it != its[-1]:
                print(f"showing iteration {it}, the last one with a usable recording",
                      file=sys.stderr)
            break
    return [first] if last is None else [first, last]


def traces_of(runs: list[RecordedRun]) -> list[TorqueTrace]:
    """Torque traces (feed-forward and applied) of recorded runs."""
    return [torque_trace(f"iteration {rr.iteration}", rr.reference, rr.run) for rr in runs]


def clips_of(runs: list[RecordedRun], effort_limits: np.ndarray) -> list[MotionClip]:
    """Motion clips (measured positions, applied torque) of recorded runs."""
    return [clip_from_run(f"iteration {rr.iteration}", rr.run, effort_limits) for rr in runs]


def summary_from_bags(bag_dir: Path) -> ExperimentSummary:
    """Per-iteration records from the diagnostics recorded in the run files."""
    col = DiagnosticsCollector()
    scenario: dict = {}
    oracle = None
    rule: StopRule | None = None
    for path in run_files(bag_dir) + sorted(Path(bag_dir).glob("pending_*.mcap")):
        with BagReader(path) as bag:
            meta = bag.metadata_record() or {}
            if SCENARIO_PARAMS_KEY in meta:
                try:
                    scenario = json.loads(meta[SCENARIO_PARAMS_KEY])
                except json.JSONDecodeError as exc:
                    raise ValueError(f"{path}: metadata {SCENARIO_PARAMS_KEY} is not JSON: "
                                     f"{exc}") from None
            if STOP_RULE_KEY in meta:
                rule = StopRule(**json.loads(meta[STOP_RULE_KEY]))
            if ORACLE_DURATION_KEY in meta:
                oracle = OracleRecord(float(meta[ORACLE_DURATION_KEY]),
                                      float(meta.get(ORACLE_TORQUE_KEY, "nan")))
            for m in bag.messages([DIAGNOSTICS_TOPIC]):
                for st in m.message.status:
                    col.add_status(st)
    records = col.pop_completed()
    origin = f"rebuilt from {len(run_files(bag_dir))} MCAP file(s)"
    stop = StopDecision(StopKind.RECORDINGS_END, origin)
    if rule is not None:
        # Apply the experiment's own stop rule: nodes still running while the experiment shut
        # down may have recorded iterations after the one it stopped at.
        for k in range(1, len(records) + 1):
            decision = rule.should_stop(records[:k])
            if decision is not None:
                records, stop = records[:k], decision.with_prefix(f"{origin}; ")
                break
    return ExperimentSummary(iterations=records, oracle=oracle, scenario=scenario, mode="ros",
                             stop=stop)


def main(argv: list[str] | None = None) -> int:
    """``ilc-report BAG_DIR [--out DIR] [--no-video]``: summary.json, table, plots and
    report.html (with the motion of the first and last run) from MCAP files."""
    from ilc_experiment.render import add_video_arguments, video_options

    p = argparse.ArgumentParser(prog="ilc-report", description=main.__doc__)
    p.add_argument("bag_dir", type=Path, help="directory with run_XXX.mcap files")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: parent)")
    add_video_arguments(p)
    a = p.parse_args(argv)
    video = video_options(p, a)
    files = run_files(a.bag_dir)
    if not files:
        print(f"ilc-report: no run_*.mcap files in {a.bag_dir}", file=sys.stderr)
        return EXIT_INPUT
    try:
        return _report(a, files, video)
    except INPUT_ERRORS as e:
        return report_input_error("ilc-report", e)


def _report(a: argparse.Namespace, files: list[Path], video) -> int:
    from robot_path.params import robot_from_params

    from ilc_experiment.report import write_report

    summary = summary_from_bags(a.bag_dir)
    first = read_run(files[0])
    names = first.reference.joint_names
    limits = None
    if summary.scenario:
        limits = robot_from_params(summary.scenario).limits.effort
    if limits is None:
        limits = np.max(np.abs(first.run.tau_m), axis=0)
    its = [r.iteration for r in summary.iterations] or [first.iteration]
    runs = first_and_last_runs(a.bag_dir, its)
    out = a.out or Path(a.bag_dir).parent
    written = write_report(out, summary, traces_of(runs), names, limits,
                           clips=clips_of(runs, limits), video=video)
    print("wrote " + ", ".join(str(f) for f in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
