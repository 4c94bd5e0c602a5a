"""Assemble one run from streamed joint-state samples (what a robot publishes), by stamp.

A sample is ``(stamp, position, velocity, effort)``: stamp in s (the publisher's clock, sim
time in the simulator), joint arrays rad, rad/s and effort in the model's joint order (the
effort as given: the learner's protocol turns a driver's unit into N m after assembly, with
``robot.effort_scale``). The run of a reference that starts at ``start`` (its
``header.stamp``) and lasts ``duration`` is every sample stamped in ``[start, start +
duration]``, plus up to ``post_roll`` s after the end that the zero-phase filter uses at the
path end. A gap is a step longer than
:func:`ilc_learner.gaps.gap_limit` of the median step (the joint_states period, which may be
longer than the controller period) and ``max_gap``. The selection stops at the first gap after
``start + duration + post_roll`` (where a simulator's hold ends and its idle ticks begin). A gap
inside the run proper is left in, so that the learner refuses the run and says where; a gap
inside the post-roll with samples after it (samples lost, or a restarted publisher) refuses the
run here: learned from a post-roll cut short, its end would differ from the same run's with the
whole post-roll. Samples that simply stop inside the post-roll (the stream ended) are taken as
they are.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Sequence

import numpy as np
from robot_path.measured_run import MeasuredRun
from robot_path.stamps import since_ns

from ilc_learner.gaps import gap_limit
from ilc_learner.learner import RunRejected

JointSample = tuple[float, Sequence[float], Sequence[float], Sequence[float]]


def samples_since(samples: Sequence[JointSample], since: float) -> list[JointSample]:
    """The samples stamped at or after ``since`` (s) of ``samples`` in stamp order (a rolling
    buffer), oldest first: only the buffer's end is visited, however long the buffer is."""
    out = []
    for r in reversed(samples):
        if r[0] < since:
            break
        out.append(r)
    out.reverse()
    return out


def select_run_samples(samples: Iterable[JointSample], start: float, duration: float,
                       post_roll: float, dt: float, max_gap: float = 0.0) -> list[JointSample]:
    """The samples of the run (see module docstring), in stamp order; ``dt`` the controller
    period, s; ``max_gap`` the longest gap bridged, s."""
    samples = samples if isinstance(samples, Sequence) else list(samples)
    lo, hi = start - 0.5 * dt, start + duration + post_roll + 0.5 * dt
    rows = sorted((r for r in samples if lo <= r[0] <= hi), key=lambda r: r[0])
    if len(rows) < 2:
        return rows
    period = float(np.median(np.diff([r[0] for r in rows])))
    step = max(dt, period)
    end = start + duration + 0.5 * step
    post_end = start + duration + post_roll - 0.5 * step
    limit = gap_limit(step, max_gap)
    for i in range(1, len(rows)):
        if rows[i][0] > end and rows[i][0] - rows[i - 1][0] > limit:
            _check_post_roll(rows[i - 1][0], rows[i][0], post_end - limit, start + duration,
                             post_roll)
            return rows[:i]
    last = rows[-1][0]
    if end < last < post_end - limit:  # the window ends early: did the stream go on?
        after = min((r[0] for r in samples if r[0] > last), default=None)
        if after is not None and after - last > limit:
            _check_post_roll(last, after, post_end - limit, start + duration, post_roll)
    return rows


def _check_post_roll(before: float, after: float, cut_before: float, end: float,
                     post_roll: float) -> None:
    """Raise :class:`RunRejected` if the gap from ``before`` to ``after`` (s) starts before
    ``cut_before``: the post-roll's end less one gap, so that a post-roll whose last sample falls
    a sample short of it (the reference end between two samples) still counts as whole."""
    if before < cut_before:
        raise RunRejected(f"post-roll cut short: no joint_states from {before:.4f} s to "
                          f"{after:.4f} s, within the {post_roll:g} s after the reference end at "
                          f"{end:.4f} s (learner.post_roll)")


def assemble_run(rows: Sequence[JointSample], joint_names: tuple[str, ...], start: float,
                 duration: float) -> MeasuredRun:
    """:class:`MeasuredRun` with ``t = stamp - start``, taken in whole nanoseconds (as the
    simulator adds them, :mod:`robot_path.stamps`); raises :class:`RunRejected` for no
    samples or a sample whose arrays do not hold one value per joint."""
    if not rows:
        raise RunRejected(f"no joint_states between {start:.3f} s and {start + duration:.3f} s")
    n = len(joint_names)
    for i, r in enumerate(rows):
        if not (len(r[1]) == len(r[2]) == len(r[3]) == n):
            raise RunRejected(f"joint_states sample {i} at {r[0]:.4f} s has position/"
                              f"velocity/effort sizes {len(r[1])}/{len(r[2])}/{len(r[3])}, "
                              f"expected {n}")
    # Joined into flat doubles first: numpy reads a list of array('d') (what rclpy and the CDR
    # decoder give) element by element, ten times slower than this for a run of 2,000 samples.
    cols = (array("d"), array("d"), array("d"))
    for r in rows:
        for col, values in zip(cols, r[1:]):
            col.extend(values)
    k = len(rows)
    t = since_ns(np.fromiter((r[0] for r in rows), float, k), start)
    q, qd, tau = (np.frombuffer(col, dtype=float).reshape(k, n) for col in cols)
    return MeasuredRun(tuple(joint_names), t, q, qd, tau)
