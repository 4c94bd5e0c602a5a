"""Joint states as real robots publish them -> a uniformly sampled run (pure, no ROS).

Real ``joint_states`` are stamped by the publisher, jittered, decimated below the controller rate
and have gaps. :func:`uniform_run` puts them on a uniform time grid of period ``dt`` (the median
stamp step, refined by a least-squares fit of the stamps against their sample numbers, each step
rounded to a whole number of periods):

- if every stamp lies within ``tolerance * dt`` of the grid, the deviations are taken as stamp
  jitter of periodic samples (what a controller loop publishes): the samples are snapped to the
  grid, and only missing grid points (dropped samples, bridged gaps) are interpolated;
- otherwise the stamps are taken as the true sample times and everything is interpolated
  linearly onto the grid.

Snapping matters: on the planar2 test motion, 20 us stamp jitter at 1 kHz gives 0.29 N m max
error in alpha when interpolated at the stamps, 0.002 N m when snapped. A known torque delay d
(s; the measured effort lags the applied torque) is compensated by reading the torque at
``t + d`` (held at the record's end). A run without missing samples and delay keeps its
samples (snapped stamps only); the flag returned says whether anything was interpolated.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from robot_path.measured_run import MeasuredRun


def uniform_run(run: MeasuredRun, dt: float, tolerance: float, torque_delay: float = 0.0
                ) -> tuple[MeasuredRun, bool]:
    """``run`` on the uniform grid of period ``dt`` (s); also whether it was changed.
    ``run.t`` must be strictly increasing (checked by the caller)."""
    t = np.asarray(run.t, dtype=float)
    steps = np.round(np.diff(t) / dt)  # periods per step: robust to jitter, no drift
    index = np.concatenate([[0.0], np.cumsum(steps)])
    if index[-1] > 0 and (steps > 0).all():  # the period of the whole record
        dt = float(np.polyfit(index, t, 1)[0])
    anchor = t[0] + float(np.median(t - t[0] - index * dt))
    dev = t - anchor - index * dt
    snapped = bool((np.abs(dev) <= tolerance * dt).all() and (np.diff(index) > 0).all())
    if snapped and torque_delay == 0.0 and int(index[-1]) == t.size - 1:
        if np.array_equal(t, anchor + index * dt):
            return run, False
        return dataclasses.replace(run, t=anchor + index * dt), False
    source = anchor + index * dt if snapped else t
    k = int(index[-1]) + 1 if snapped else int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    grid = (anchor if snapped else t[0]) + np.arange(k) * dt

    def interp(values: np.ndarray, at: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        return np.column_stack([np.interp(at, source, values[:, j])
                                for j in range(values.shape[1])])

    tau = interp(run.tau_m, grid + torque_delay)
    return MeasuredRun(run.joint_names, grid, interp(run.q_m, grid), interp(run.qd_m, grid),
                       tau), True
