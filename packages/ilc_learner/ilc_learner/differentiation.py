"""Zero-phase low-pass filtering and differentiation of uniformly sampled joint positions.

Method (chosen over Savitzky-Golay for its clean, documented frequency response):

1. **Filter**: a Butterworth low-pass of order 4 (``scipy.signal.butter``, second-order sections)
   run forward and backward (``sosfiltfilt``). The result has **zero phase** at every frequency
   (no time lag between the filtered signal and the data) and magnitude
   ``|H(f)|^2 = 1 / (1 + (f / cutoff_hz)^8)``: ``cutoff_hz`` is the frequency attenuated by
   -6 dB (half amplitude), 0.4 % attenuation at ``cutoff_hz / 2``, < 2e-5 at ``cutoff_hz / 4``,
   and an 8th-order roll-off (-160 dB/decade) above it.
2. **Differentiate** the filtered positions by central differences: ``qd_k = (q_(k+1) - q_(k-1)) /
   (2 dt)``, ``qdd_k = (q_(k+1) - 2 q_k + q_(k-1)) / dt^2`` (also zero-phase; relative gain error
   ``(2 pi f dt)^2 / 6`` resp. ``/ 12``, 0.26 % resp. 0.13 % at 20 Hz and 1 kHz).

Edge handling: before filtering the record is extended by ``ceil(6 fs / cutoff_hz)`` samples at
each end (long enough for the filter transient to decay to ~1e-6) and the filter starts in steady
state; derivatives are taken on the extended signal, then cropped, so the edge samples use the
same central stencils.

- ``padding="rest"`` (default) holds the first/last sample: exact for a robot at rest before and
  after the record (the simulator starts at rest; a complete run ends holding the last point). A
  genuine step of the acceleration at the start (time-optimal motion starts at full acceleration)
  is then smoothed over about ``1 / cutoff_hz``, as anywhere else.
- ``padding="odd"`` reflects the record through its edge sample (value and slope continue): for
  signals moving at the edges. The acceleration within ~``1 / cutoff_hz`` of an edge is biased
  toward zero (the reflection flips its sign).

Arrays: time ``t`` ``(K,)`` s (uniform, strictly increasing), positions ``(K, n)`` rad (any unit
works; derivatives are in that unit per s and per s^2).
"""

from __future__ import annotations

import functools
import threading
from types import ModuleType
from typing import Literal, NamedTuple

import numpy as np

FILTER_ORDER = 4
MIN_SAMPLES = 5
PAD_CUTOFF_PERIODS = 6.0

Padding = Literal["rest", "odd"]


def _signal() -> ModuleType:
    """``scipy.signal``, imported on first use: about 1 s (2 s under load) that a node's
    start-up need not wait for (:func:`preload` imports it in the background)."""
    import scipy.signal

    return scipy.signal


def preload() -> threading.Thread:
    """Import ``scipy.signal`` on a daemon thread (e.g. while a node waits for its first run);
    a filter call meanwhile waits for the import to finish."""
    thread = threading.Thread(target=_signal, name="preload-scipy.signal", daemon=True)
    thread.start()
    return thread


class FilteredMotion(NamedTuple):
    """Low-pass filtered positions and their derivatives, each ``(K, n)``: rad, rad/s, rad/s^2."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def check_increasing(t: np.ndarray, what: str = "sample times") -> None:
    """Raise ValueError naming the first sample of the times ``t`` (s) that is not later than
    the one before it (``what``: how the message names ``t``)."""
    step = np.diff(t)
    if (step <= 0).any():
        k = int(np.flatnonzero(step <= 0)[0])
        raise ValueError(f"{what} not strictly increasing at sample {k + 1} "
                         f"({t[k]:.6f} s -> {t[k + 1]:.6f} s)")


def sample_period(t: np.ndarray, tolerance: float = 0.01) -> float:
    """Period ``dt`` (s) of uniformly sampled, strictly increasing times ``t`` (``(K,)``, K >= 2).

    Raises ValueError naming the first bad sample when ``t`` is not finite, not strictly
    increasing, or not uniform (a step deviates from the median step by more than
    ``tolerance * dt``, e.g. a missing sample).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"sample times need shape (K>=2,), got {t.shape}")
    if not np.isfinite(t).all():
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"sample time {k} is not finite ({t[k]})")
    check_increasing(t)
    step = np.diff(t)
    dt = float(np.median(step))
    bad = np.abs(step - dt) > tolerance * dt
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"non-uniform sampling at sample {k + 1}: step {step[k] * 1e3:.4g} ms "
                         f"after t = {t[k]:.6f} s, nominal period {dt * 1e3:.4g} ms")
    return dt


def lowpass_sos(dt: float, cutoff_hz: float) -> np.ndarray:
    """Second-order sections of the order-4 Butterworth low-pass at ``cutoff_hz``, period ``dt``
    (designed once per pair: every run of a learner has the same; a copy is returned)."""
    return _lowpass_sos(float(dt), float(cutoff_hz)).copy()


@functools.lru_cache(maxsize=16)
def _lowpass_sos(dt: float, cutoff_hz: float) -> np.ndarray:
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"sample period must be a positive number of seconds, got {dt}")
    nyquist = 0.5 / dt
    if not (np.isfinite(cutoff_hz) and 0 < cutoff_hz < nyquist):
        raise ValueError(f"cutoff_hz must be in (0, {nyquist:g}) Hz (the Nyquist frequency at "
                         f"dt = {dt:g} s), got {cutoff_hz}")
    return _signal().butter(FILTER_ORDER, cutoff_hz, btype="low", output="sos", fs=1.0 / dt)


def _pad_length(dt: float, cutoff_hz: float) -> int:
    return int(np.ceil(PAD_CUTOFF_PERIODS / (cutoff_hz * dt)))


def _extend(x: np.ndarray, n_pad: int, padding: Padding) -> np.ndarray:
    if padding == "rest":
        return np.concatenate([np.repeat(x[:1], n_pad, axis=0), x,
                               np.repeat(x[-1:], n_pad, axis=0)])
    if padding == "odd":
        m = min(n_pad, x.shape[0] - 1)
        head = 2.0 * x[:1] - x[m:0:-1]
        tail = 2.0 * x[-1:] - x[-2:-m - 2:-1]
        ext = np.concatenate([head, x, tail])
        if m < n_pad:  # record shorter than the pad: hold the reflected ends
            ext = np.concatenate([np.repeat(ext[:1], n_pad - m, axis=0), ext,
                                  np.repeat(ext[-1:], n_pad - m, axis=0)])
        return ext
    raise ValueError(f"padding must be 'rest' or 'odd', got {padding!r}")


def _check_samples(x: np.ndarray, k: int, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] != k:
        raise ValueError(f"{name} has shape {x.shape}, expected ({k}, n) for {k} sample times")
    if k < MIN_SAMPLES:
        raise ValueError(f"too few samples to differentiate: {k} (need >= {MIN_SAMPLES})")
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        r, c = bad[0]
        raise ValueError(f"{name} sample {r} column {c} is not finite ({x[r, c]})")
    return x


def lowpass(t: np.ndarray, x: np.ndarray, cutoff_hz: float, padding: Padding = "rest",
            tolerance: float = 0.01) -> np.ndarray:
    """Zero-phase low-pass of ``x`` (``(K, n)`` or ``(K,)``) sampled at uniform times ``t``.

    Same filter and edge extension as :func:`differentiate`; used e.g. to filter measured torques
    consistently with the positions. Returns an array of the shape of ``x``.
    """
    t = np.asarray(t, dtype=float)
    y, n_pad, _ = _filtfilt(t, x, "signal", cutoff_hz, padding, tolerance)
    y = y[n_pad:n_pad + t.size]
    return y[:, 0] if np.ndim(x) == 1 else y


def _filtfilt(t: np.ndarray, x: np.ndarray, name: str, cutoff_hz: float, padding: Padding,
              tolerance: float) -> tuple[np.ndarray, int, float]:
    """The zero-phase filtered, edge-extended samples ``x`` (``name`` in errors) at times ``t``,
    ``(K + 2 n_pad, n)``; also ``n_pad`` and the period (s)."""
    x2 = _check_samples(x, t.size, name)
    dt = sample_period(t, tolerance)
    sos = lowpass_sos(dt, cutoff_hz)
    n_pad = _pad_length(dt, cutoff_hz)
    y = _signal().sosfiltfilt(sos, _extend(x2, n_pad, padding), axis=0, padtype=None)
    return y, n_pad, dt


def differentiate(t: np.ndarray, q: np.ndarray, cutoff_hz: float, padding: Padding = "rest",
                  tolerance: float = 0.01) -> FilteredMotion:
    """Zero-phase filtered positions, velocities and accelerations of samples ``q`` at times ``t``.

    Args:
        t: sample times ``(K,)`` s, uniform (within ``tolerance`` of the period) and strictly
            increasing, K >= 5.
        q: positions ``(K, n)`` (or ``(K,)``), finite.
        cutoff_hz: -6 dB frequency of the zero-phase filter (Hz), below the Nyquist frequency.
        padding: edge extension, ``"rest"`` (hold; robot at rest outside the record) or ``"odd"``.

    Returns:
        :class:`FilteredMotion` ``(q, qd, qdd)``, each of the shape of ``q``.

    Raises:
        ValueError: non-finite values, bad shapes, too few samples, non-uniform or
            non-increasing times, or a cutoff outside (0, Nyquist).
    """
    t = np.asarray(t, dtype=float)
    squeeze = np.ndim(q) == 1
    y, n_pad, dt = _filtfilt(t, q, "positions", cutoff_hz, padding, tolerance)
    core = slice(n_pad, n_pad + t.size)
    lo = slice(n_pad - 1, n_pad - 1 + t.size)
    hi = slice(n_pad + 1, n_pad + 1 + t.size)
    qf = y[core]
    qd = (y[hi] - y[lo]) / (2.0 * dt)
    qdd = (y[hi] - 2.0 * qf + y[lo]) / (dt * dt)
    if squeeze:
        return FilteredMotion(qf[:, 0], qd[:, 0], qdd[:, 0])
    return FilteredMotion(qf, qd, qdd)
