"""Write an experiment's results: summary.json, table.txt, the PNG plots and report.html (with
the motion video when clips and video options are given)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from robot_path.jtc_interpolation import interpolate_effort
from robot_path.measured_run import MeasuredRun
from robot_path.reference import JointReference

from ilc_experiment.foxglove_layout import write_foxglove_layout
from ilc_experiment.html_report import write_html_report
from ilc_experiment.motion import MotionClip
from ilc_experiment.plots import TorqueTrace, plot_convergence, plot_torque, worst_joint
from ilc_experiment.render import RenderOptions, render_scenario_motion
from ilc_experiment.summary import ExperimentSummary, table


def torque_trace(label: str, ref: JointReference, run: MeasuredRun) -> TorqueTrace:
    """Feed-forward (reference effort at the run's samples), commanded and applied torque."""
    ff = interpolate_effort(ref.t, ref.effort, run.t) if ref.effort is not None else \
        np.zeros_like(run.tau_m)
    return TorqueTrace(label, run.t, ff, run.tau_m, run.tau_cmd)


def write_report(out_dir: Path, summary: ExperimentSummary, traces: list[TorqueTrace],
                 joint_names: tuple[str, ...], effort_limits: np.ndarray, *,
                 clips: list[MotionClip] | None = None,
                 video: RenderOptions | None = None) -> list[Path]:
    """Write summary.json, table.txt, convergence.png, (with traces) torque.png,
    foxglove_layout.json (for this robot) and report.html; with ``video`` (None: no video) and
    ``clips`` also the motion animation and filmstrip (rendered from the scenario's plant, see
    :mod:`ilc_experiment.render`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [summary.write(out_dir)]
    (out_dir / "table.txt").write_text(table(summary) + "\n")
    files.append(out_dir / "table.txt")
    if summary.iterations:
        files.append(plot_convergence(summary, out_dir / "convergence.png"))
    traces = [tr for tr in traces if tr.t.size]
    if traces:
        j = worst_joint(traces, effort_limits)
        files.append(plot_torque(traces, j, joint_names[j], float(effort_limits[j]),
                                 out_dir / "torque.png"))
    files.append(write_foxglove_layout(out_dir / "foxglove_layout.json", joint_names,
                                       effort_limits))
    motion = None
    if video is not None:
        motion = render_scenario_motion(summary.scenario, clips or [], out_dir, video)
        files += [p for p in (motion.animation, motion.filmstrip) if p is not None]
        if motion.note:
            print(motion.note)
    files.append(write_html_report(out_dir, summary, motion))
    return files
