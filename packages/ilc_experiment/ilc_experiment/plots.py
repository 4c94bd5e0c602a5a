"""PNG plots of an experiment: convergence per iteration and torque against the limit."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ilc_experiment.summary import ExperimentSummary


@dataclass(frozen=True)
class TorqueTrace:
    """Torques of one run, N m, arrays ``(K, n)`` at times ``t`` (``(K,)`` s)."""

    label: str
    t: np.ndarray
    feedforward: np.ndarray
    applied: np.ndarray
    commanded: np.ndarray | None = None


def plot_convergence(summary: ExperimentSummary, path: Path) -> Path:
    """Duration and RMS/max tracking error per iteration, with the oracle duration T*."""
    it = [r.iteration for r in summary.iterations]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(it, [r.duration_s for r in summary.iterations], "o-", label="planned duration")
    if summary.oracle:
        ax1.axhline(summary.oracle.duration_s, color="k", ls="--",
                    label=f"oracle T* = {summary.oracle.duration_s:.3f} s")
    ax1.set_ylabel("duration [s]")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.semilogy(it, [r.rms_tracking_error_rad for r in summary.iterations], "o-", label="RMS")
    ax2.semilogy(it, [r.max_tracking_error_rad for r in summary.iterations], "s--", label="max")
    ax2.set_ylabel("tracking error [rad]")
    ax2.set_xlabel("iteration")
    ax2.legend()
    ax2.grid(alpha=0.3, which="both")
    fig.suptitle(f"ILC time-optimal: {summary.scenario.get('scenario.name', '')}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_torque(traces: list[TorqueTrace], j: int, joint: str, limit: float, path: Path) -> Path:
    """One panel per run: joint ``j``'s feed-forward, commanded (if known), applied vs +-limit."""
    fig, axes = plt.subplots(len(traces), 1, figsize=(7, 2.8 * len(traces)), squeeze=False)
    for ax, tr in zip(axes[:, 0], traces):
        ax.plot(tr.t, tr.feedforward[:, j], "C0--", lw=1, label="feed-forward (plan)")
        if tr.commanded is not None:
            ax.plot(tr.t, tr.commanded[:, j], "C1", lw=1, label="commanded (ff + PD)")
        ax.plot(tr.t, tr.applied[:, j], "C2", lw=1, alpha=0.8, label="applied (measured)")
        for sgn in (1, -1):
            ax.axhline(sgn * limit, color="r", ls=":", lw=1)
        ax.set_title(f"{tr.label}: joint {joint} (limit {limit:g} N m)")
        ax.set_ylabel("torque [N m]")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def worst_joint(traces: list[TorqueTrace], limits: np.ndarray) -> int:
    """Index of the joint with the largest |commanded (else applied)| / limit in any trace."""
    best, worst = -1.0, 0
    for tr in traces:
        tau = tr.commanded if tr.commanded is not None else tr.applied
        if tau.size == 0:
            continue
        ratio = np.max(np.abs(tau) / limits[None, :], axis=0)
        j = int(np.argmax(ratio))
        if ratio[j] > best:
            best, worst = float(ratio[j]), j
    return worst
