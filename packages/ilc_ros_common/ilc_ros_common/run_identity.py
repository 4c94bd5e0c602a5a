"""Run identity on the wire: which learning iteration a reference belongs to.

A reference (``trajectory_msgs/JointTrajectory``) carries its iteration in ``header.frame_id``
as ``ilc_iteration=<k>`` (the controller ignores the frame of a joint-space trajectory); a model
correction carries the iteration it was learned from in ``layout.data_offset``. A reference
without the tag (from ``ros2 topic pub``, MoveIt or a user's node) belongs to the iteration after
the newest correction seen (0 before any). No node numbers iterations by counting messages, so a
restarted node, a replayed bag and a repeated run keep their numbers.

An approach move (the rest-to-rest move from where the arm is to the path start before learning
run k, :mod:`robot_path.approach`) carries ``ilc_approach=<k>``: it is executed, recorded and
shown like any reference, but it is not a run of the learning loop and is never learned from.
"""

from __future__ import annotations

import re

ITERATION_TAG_PREFIX = "ilc_iteration="
APPROACH_TAG_PREFIX = "ilc_approach="
_TAG = re.compile(r"^ilc_iteration=(\d+)$")
_APPROACH = re.compile(r"^ilc_approach=(\d+)$")


def iteration_tag(iteration: int) -> str:
    """``header.frame_id`` of the reference of ``iteration`` (>= 0)."""
    if iteration < 0:
        raise ValueError(f"iteration {iteration} must be >= 0")
    return f"{ITERATION_TAG_PREFIX}{int(iteration)}"


def tagged_iteration(frame_id: str) -> int | None:
    """The iteration in a reference's ``header.frame_id`` (None: no tag)."""
    m = _TAG.match(frame_id.strip())
    return int(m.group(1)) if m else None


def approach_tag(iteration: int) -> str:
    """``header.frame_id`` of the approach move before the run of ``iteration`` (>= 0)."""
    if iteration < 0:
        raise ValueError(f"iteration {iteration} must be >= 0")
    return f"{APPROACH_TAG_PREFIX}{int(iteration)}"


def tagged_approach(frame_id: str) -> int | None:
    """The iteration an approach move leads to, from its ``header.frame_id`` (None: not an
    approach move)."""
    m = _APPROACH.match(frame_id.strip())
    return int(m.group(1)) if m else None


def reference_iteration(frame_id: str, last_correction: int | None) -> int:
    """Iteration of a reference: its tag, else one more than the newest correction's iteration
    (``last_correction``, None before any), else 0."""
    tagged = tagged_iteration(frame_id)
    if tagged is not None:
        return tagged
    return 0 if last_correction is None else last_correction + 1
