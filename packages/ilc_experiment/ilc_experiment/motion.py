"""The motion of runs as the report shows it: joint positions and torques on one time grid.

A :class:`MotionClip` is one executed run: measured joint positions (rad) and the torque the
controller commanded (N m; the applied torque when the commanded one is unknown, as in a
recording) at times ``t`` (s since the reference start), with each joint's effort limit. The
report plays iteration 0 beside the last iteration on the same clock: :func:`frame_times` gives
the common frame times, :func:`sample_clip` each clip's state at them (a clip that has ended
holds its last sample). No ROS, no rendering here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from robot_path.measured_run import MeasuredRun

#: |applied torque| / limit at or above which a joint counts as saturated when only the applied
#: (clipped) torque is known.
SATURATION_RATIO = 0.999


@dataclass(frozen=True)
class MotionClip:
    """One run: ``t`` ``(K,)`` s, ``q`` ``(K, n)`` rad, ``tau`` ``(K, n)`` N m, ``limits``
    ``(n,)`` N m, ``saturated`` ``(K, n)`` bool (joint clipped at its limit)."""

    label: str
    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    limits: np.ndarray
    saturated: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0


def clip_from_run(label: str, run: MeasuredRun, limits: np.ndarray) -> MotionClip:
    """Clip of a measured run; torque = commanded (before saturation) when known, else applied.

    Raises ValueError for a run without samples or limits of the wrong size.
    """
    limits = np.asarray(limits, dtype=float)
    n = len(run.joint_names)
    if run.t.size == 0:
        raise ValueError(f"{label}: the run has no samples")
    if limits.shape != (n,) or not np.all(limits > 0):
        raise ValueError(f"{label}: need {n} positive effort limits, got {limits.tolist()}")
    if run.tau_cmd is not None:
        tau = np.asarray(run.tau_cmd, float)
        sat = np.abs(tau) > limits[None, :]
    else:
        tau = np.asarray(run.tau_m, float)
        sat = np.abs(tau) >= SATURATION_RATIO * limits[None, :]
    return MotionClip(label, tuple(run.joint_names), np.asarray(run.t, float),
                      np.asarray(run.q_m, float), tau, limits, sat)


def frame_times(clips: list[MotionClip], fps: float) -> np.ndarray:
    """Frame times, s: ``0, 1/fps, ...`` up to the longest clip's end (one frame at least)."""
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"frame rate must be finite and > 0, got {fps}")
    end = max((c.t[-1] for c in clips), default=0.0)
    return np.arange(int(np.floor(end * fps + 1e-9)) + 1) / fps


def sample_clip(clip: MotionClip, times: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """``(q, tau, saturated)`` of ``clip`` at ``times``: the last sample at or before each time
    (the first before the clip starts, the last after it ends); shapes ``(F, n)``."""
    k = np.searchsorted(clip.t, np.asarray(times, float) + 1e-9, side="right") - 1
    k = np.clip(k, 0, clip.t.size - 1)
    return clip.q[k], clip.tau[k], clip.saturated[k]


def save_clips(path: Path, clips: list[MotionClip]) -> Path:
    """Write clips to one ``.npz`` (for the render process)."""
    arrays: dict[str, np.ndarray] = {"count": np.array(len(clips))}
    for i, c in enumerate(clips):
        arrays.update({f"{i}_label": np.array(c.label), f"{i}_names": np.array(c.joint_names),
                       f"{i}_t": c.t, f"{i}_q": c.q, f"{i}_tau": c.tau,
                       f"{i}_limits": c.limits, f"{i}_saturated": c.saturated})
    np.savez(path, **arrays)
    return Path(path)


def load_clips(path: Path) -> list[MotionClip]:
    """Clips written by :func:`save_clips`."""
    with np.load(path) as z:
        return [MotionClip(str(z[f"{i}_label"]), tuple(str(s) for s in z[f"{i}_names"]),
                           z[f"{i}_t"], z[f"{i}_q"], z[f"{i}_tau"], z[f"{i}_limits"],
                           z[f"{i}_saturated"].astype(bool))
                for i in range(int(z["count"]))]
