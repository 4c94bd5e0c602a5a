"""What a 3D view of the robot shows, from what the robot publishes: the arm's link poses and
the reference's ghost, at most ``rate_hz`` per second of stamp time. The one definition of it,
for the live Foxglove server (``ilc_foxglove``) and the recordings (:mod:`ilc_recording.recorder`,
:mod:`ilc_recording.robot_channels`).

Pure: joint states come in as names, stamps and positions (a driver's own joint order, extra
joints ignored); out come the parent -> child link transforms of :mod:`robot_path.link_frames`
for the measured arm and, while a reference runs, the same tree under ``reference/`` at the
reference's position for the same instant (held at its first point before the start and at its
last after the end).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from robot_path.joint_selection import JointSelection, JointSelectionError
from robot_path.jtc_interpolation import interpolate_reference
from robot_path.link_frames import LinkFrames, LinkTransform
from robot_path.reference import JointReference

#: Link-name prefix of the reference ghost's tree.
REFERENCE_PREFIX = "reference/"


@dataclass(frozen=True)
class Frames:
    """Transforms to show at ``stamp_ns``: ``moving`` every time, ``static`` when it changed
    (the first time, and the ghost's tree the first time a reference is shown)."""

    stamp_ns: int
    moving: list[LinkTransform]
    static: list[LinkTransform]


class RobotView:
    """Link transforms of the measured arm and its reference ghost.

    Args:
        frames: the robot's link tree.
        rate_hz: at most this many updates per second of joint-state stamps (> 0).
    """

    def __init__(self, frames: LinkFrames, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"robot view rate must be > 0 Hz, got {rate_hz}")
        self.frames = frames
        self.period_ns = round(1e9 / rate_hz)
        self._next_ns: int | None = None
        self.select = JointSelection(frames.joint_names)
        self._reference: tuple[JointReference, int | None] | None = None
        self._static_sent = False
        self._ghost_static_sent = False

    def set_reference(self, ref: JointReference, start_ns: int) -> None:
        """The reference now running, from ``start_ns`` (0: from the next joint state on, as a
        controller starts a trajectory stamped zero); its joints in any order (a
        JointSelectionError names the missing ones)."""
        if ref.joint_names != self.frames.joint_names:
            pick = self.select.index(ref.joint_names)
            ref = JointReference(self.frames.joint_names, ref.t, ref.positions[:, pick],
                                 None if ref.velocities is None else ref.velocities[:, pick],
                                 None if ref.accelerations is None
                                 else ref.accelerations[:, pick])
        self._reference = (ref, start_ns if start_ns > 0 else None)

    @property
    def reference(self) -> JointReference | None:
        """The reference set last, in the model's joint order (None before one)."""
        return None if self._reference is None else self._reference[0]

    def _positions(self, names: tuple[str, ...], position) -> np.ndarray | None:
        """The model's joint positions from a message's (names, positions); None if a joint is
        missing or a value is not finite."""
        try:
            q = self.select.select(names, position)
        except JointSelectionError:
            return None
        return q if np.isfinite(q).all() else None

    def due(self, stamp_ns: int) -> bool:
        """True if a joint state stamped ``stamp_ns`` (ns) is shown (the rate limit allows it):
        a caller can skip decoding the others."""
        return self._next_ns is None or stamp_ns >= self._next_ns

    def on_joint_state(self, stamp_ns: int, names, position) -> Frames | None:
        """Transforms for one joint state, or None (too soon, or not this robot's joints)."""
        if not self.due(stamp_ns):
            return None
        q = self._positions(tuple(names), position)
        if q is None:
            return None
        self._next_ns = stamp_ns + self.period_ns
        moving = self.frames.transforms(q, static=False)
        static: list[LinkTransform] = []
        if not self._static_sent:
            static = self.frames.transforms(q, static=True)
            self._static_sent = True
        if self._reference is not None:
            ref, start = self._reference
            if start is None:
                start = stamp_ns
                self._reference = (ref, start)
            t = np.array([(stamp_ns - start) * 1e-9])
            q_ref, _, _ = interpolate_reference(ref.t, ref.positions, ref.velocities,
                                                ref.accelerations, t)
            moving += self.frames.transforms(q_ref[0], static=False, prefix=REFERENCE_PREFIX)
            if not self._ghost_static_sent:
                static += self.frames.transforms(q_ref[0], static=True,
                                                 prefix=REFERENCE_PREFIX)
                self._ghost_static_sent = True
        return Frames(stamp_ns, moving, static)
