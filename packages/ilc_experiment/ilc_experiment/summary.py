"""Per-iteration records of an experiment, the progress line, the result table and summary.json.

summary.json::

    {"iterations": [{"iteration", "duration_s", "rms_tracking_error_rad",
                     "max_tracking_error_rad", "max_torque_ratio", "saturated_fraction",
                     "dtau_norm", "alpha_norm", "plan_time_s",
                     "identified": {"payload_mass_kg", "payload_com_x_m", ...,
                                    "coulomb:<joint>", "viscous:<joint>", "armature:<joint>"}
                                   (hybrid mode; {} otherwise)}, ...],
     "oracle": {"duration_s", "max_torque_ratio"},
     "gains": {"source": "model" | "scenario", "rate_hz", "bandwidth_hz", "damping_ratio",
               "joints", "kp", "kd", "inertia_low", "inertia_high", "warnings"},
     "scenario": {...flat scenario parameters...},
     "mode": "offline" | "ros", "converged": bool, "stop_reason": str,
     "stop_kind": one of :class:`ilc_experiment.stop_decision.StopKind` or null,
     "retries": [{"iteration", "retry", "reason"}, ...],   # references the planner repeated
     "respawns": [{"node", "exit_code", "respawn"}, ...],  # nodes the runner restarted
     "refusals": [{"iteration", "reason"}, ...],           # runs the learner refused to learn
     "faults": [str, ...]}                                 # non-fatal error reports

Units: durations and times s, tracking errors rad, torques as ratios of the effort limit,
dtau_norm / alpha_norm RMS N m.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ilc_experiment.stop_decision import StopDecision, StopKind

ITERATION_KEYS = ("iteration", "duration_s", "rms_tracking_error_rad", "max_tracking_error_rad",
                  "max_torque_ratio", "saturated_fraction", "dtau_norm", "alpha_norm",
                  "plan_time_s")


@dataclass(kw_only=True)
class IterationRecord:
    """Figures of one learning iteration (plan i with alpha_(i-1), run i, alpha_i learned)."""

    iteration: int
    duration_s: float
    rms_tracking_error_rad: float
    max_tracking_error_rad: float
    max_torque_ratio: float
    saturated_fraction: float
    dtau_norm: float
    alpha_norm: float
    plan_time_s: float
    #: hybrid mode: identified parameters after this run (kg, m, N m, N m s/rad, kg m^2).
    identified: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IterationRecord:
        rec = cls(**{k: (int(d[k]) if k == "iteration" else float(d[k])) for k in ITERATION_KEYS})
        rec.identified = {str(k): float(v) for k, v in (d.get("identified") or {}).items()}
        return rec


@dataclass
class OracleRecord:
    """The planner with the true plant's model, executed on the plant: ``duration_s`` T* is the
    shortest plan the plant can follow within the planned torque (docs/method.md)."""

    duration_s: float
    max_torque_ratio: float


@dataclass(kw_only=True)
class ExperimentSummary:
    """An experiment's records, oracle, flat scenario, mode and why it stopped (None: it has
    not, or ended without a decision)."""

    iterations: list[IterationRecord] = field(default_factory=list)
    oracle: OracleRecord | None = None
    scenario: dict[str, Any] = field(default_factory=dict)
    mode: str = "offline"
    stop: StopDecision | None = None

    @property
    def converged(self) -> bool:
        return self.stop is not None and self.stop.converged

    @property
    def stop_reason(self) -> str:
        return self.stop.reason if self.stop is not None else ""
    retries: list[dict[str, Any]] = field(default_factory=list)
    respawns: list[dict[str, Any]] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)
    #: runs the learner refused to learn (``{"iteration", "reason"}``; the planner repeats them)
    refusals: list[dict[str, Any]] = field(default_factory=list)
    #: the controller gains and their check (``robot_path.gains.GainReport.as_dict``)
    gains: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "iterations": [asdict(r) for r in self.iterations],
            "oracle": asdict(self.oracle) if self.oracle else None,
            "scenario": self.scenario,
            "mode": self.mode,
            "converged": self.converged,
            "stop_reason": self.stop_reason,
            "stop_kind": str(self.stop.kind) if self.stop is not None else None,
            "retries": self.retries,
            "respawns": self.respawns,
            "refusals": self.refusals,
            "faults": self.faults,
            "gains": self.gains,
        }

    def write(self, out_dir: Path) -> Path:
        out_dir.mkdir(parents=True, exist_ok=True)
        p = out_dir / "summary.json"
        p.write_text(json.dumps(self.to_json(), indent=2, default=json_default) + "\n")
        return p

    @classmethod
    def read(cls, path: Path) -> ExperimentSummary:
        d = json.loads(Path(path).read_text())
        o = d.get("oracle")
        kind = d.get("stop_kind")
        stop = StopDecision(StopKind(kind), d.get("stop_reason", "")) if kind else None
        return cls(iterations=[IterationRecord.from_dict(r) for r in d["iterations"]],
                   oracle=OracleRecord(**o) if o else None, scenario=d.get("scenario", {}),
                   mode=d.get("mode", ""), stop=stop, retries=list(d.get("retries", [])),
                   respawns=list(d.get("respawns", [])), faults=list(d.get("faults", [])),
                   refusals=list(d.get("refusals", [])),
                   gains=dict(d.get("gains", {})))


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy arrays and scalars (scenario values)."""
    if isinstance(o, np.ndarray | np.generic):
        return o.tolist()
    raise TypeError(f"value {o!r} of type {type(o).__name__} is not JSON serializable")


def progress_line(r: IterationRecord, oracle: OracleRecord | None) -> str:
    """One line per iteration: duration (and gap to the oracle), tracking error, torque."""
    gap = ""
    if oracle and math.isfinite(oracle.duration_s) and oracle.duration_s > 0:
        gap = f" ({100.0 * (r.duration_s / oracle.duration_s - 1.0):+.2f}% vs T*)"
    return (f"iter {r.iteration:2d}  T={r.duration_s:.4f} s{gap}  "
            f"rms e={r.rms_tracking_error_rad:.2e} rad  max e={r.max_tracking_error_rad:.2e} rad  "
            f"max|tau|/lim={r.max_torque_ratio:.3f}  sat={100 * r.saturated_fraction:.1f}%  "
            f"|dtau|={r.dtau_norm:.3f} N m  |alpha|={r.alpha_norm:.3f} N m  "
            f"plan {1e3 * r.plan_time_s:.0f} ms")


def table(summary: ExperimentSummary) -> str:
    """Result table (fixed-width text)."""
    hybrid = any(r.identified for r in summary.iterations)
    head = (f"{'iter':>4} {'T [s]':>9} {'rms e [rad]':>12} {'max e [rad]':>12} "
            f"{'max tau/lim':>11} {'sat [%]':>8} {'|dtau| [Nm]':>11} {'|alpha| [Nm]':>12} "
            f"{'plan [ms]':>9}" + (f" {'m_id [kg]':>9} {'com_id [m]':>24}" if hybrid else ""))
    lines = [head, "-" * len(head)]
    for r in summary.iterations:
        line = (f"{r.iteration:>4} {r.duration_s:>9.4f} {r.rms_tracking_error_rad:>12.3e} "
                f"{r.max_tracking_error_rad:>12.3e} {r.max_torque_ratio:>11.3f} "
                f"{100 * r.saturated_fraction:>8.2f} {r.dtau_norm:>11.3f} "
                f"{r.alpha_norm:>12.3f} {1e3 * r.plan_time_s:>9.1f}")
        if hybrid:
            d = r.identified
            com = ",".join(f"{d.get(f'payload_com_{a}_m', float('nan')):.4f}" for a in "xyz")
            line += f" {d.get('payload_mass_kg', float('nan')):>9.3f} {com:>24}"
        lines.append(line)
    for r in summary.refusals:
        lines.append(f"learner refused run {r['iteration']}: {r['reason']}")
    if summary.oracle:
        lines.append(f"oracle T* = {summary.oracle.duration_s:.4f} s, max tau/lim on the plant = "
                     f"{summary.oracle.max_torque_ratio:.3f}")
    return "\n".join(lines)
