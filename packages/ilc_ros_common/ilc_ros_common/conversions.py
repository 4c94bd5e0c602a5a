"""Array <-> ROS message conversion (standard messages only; imports messages, never rclpy).

Contract (docs/architecture.md):

* reference: ``trajectory_msgs/JointTrajectory``; points at the controller period with positions,
  velocities, accelerations and effort = feed-forward torque (N m); ``header.stamp`` zero = start
  now; strictly increasing ``time_from_start``; last point at rest.
* joint states: ``sensor_msgs/JointState``; effort = applied torque, N m.
* the hybrid learner's state (normal equations): ``std_msgs/Float64MultiArray``
  (:func:`normal_equations_to_msg`).
* model corrections: :mod:`ilc_ros_common.correction_msg`.
* ``diagnostic_msgs/DiagnosticArray``: :mod:`ilc_ros_common.diagnostics`.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration, Time
from robot_path.parametric import NormalEquations, ParametricError
from robot_path.reference import JointReference, ReferenceError
from robot_path.stamps import (
    from_ns,
    from_ns_int,
    ns_from_sec_nanosec,
    ns_from_sec_nanosec_int,
    ns_int,
    sec_nanosec_int,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def seconds_to_duration(t: float) -> Duration:
    """``builtin_interfaces/Duration`` of ``t`` seconds (rounded to the nanosecond)."""
    sec, nanosec = sec_nanosec_int(ns_int(t))
    return Duration(sec=sec, nanosec=nanosec)


def time_to_seconds(t: Time) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""
    return from_ns_int(ns_from_sec_nanosec_int(t.sec, t.nanosec))


def seconds_to_time(t: float) -> Time:
    """``builtin_interfaces/Time`` of ``t`` seconds (rounded to the nanosecond)."""
    sec, nanosec = sec_nanosec_int(ns_int(t))
    return Time(sec=sec, nanosec=nanosec)


def reference_to_msg(ref: JointReference, frame_id: str = "") -> JointTrajectory:
    """JointTrajectory of a reference (stamp zero: start on receipt)."""
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = list(ref.joint_names)
    pts = []
    vel, acc, eff = ref.velocities, ref.accelerations, ref.effort
    for k in range(ref.t.size):
        p = JointTrajectoryPoint()
        p.positions = ref.positions[k].tolist()
        if vel is not None:
            p.velocities = vel[k].tolist()
        if acc is not None:
            p.accelerations = acc[k].tolist()
        if eff is not None:
            p.effort = eff[k].tolist()
        p.time_from_start = seconds_to_duration(float(ref.t[k]))
        pts.append(p)
    msg.points = pts
    return msg


def _field_array(points, name: str, n: int) -> np.ndarray | None:
    lengths = {len(getattr(p, name)) for p in points}
    if lengths == {0}:
        return None
    if len(lengths) != 1 or lengths != {n}:
        bad = next(i for i, p in enumerate(points) if len(getattr(p, name)) != n)
        raise ReferenceError(f"point {bad} has {len(getattr(points[bad], name))} {name}, "
                             f"expected {n} (one per joint)")
    return np.array([getattr(p, name) for p in points], dtype=float)


def msg_to_reference(msg: JointTrajectory) -> JointReference:
    """Arrays of a JointTrajectory; raises ReferenceError on inconsistent point sizes."""
    n = len(msg.joint_names)
    pts = msg.points
    if not pts:
        raise ReferenceError("trajectory has no points")
    if n == 0:
        raise ReferenceError("trajectory has no joint names")
    pos = _field_array(pts, "positions", n)
    if pos is None:
        raise ReferenceError("trajectory points have no positions")
    t = from_ns(ns_from_sec_nanosec([p.time_from_start.sec for p in pts],
                                    [p.time_from_start.nanosec for p in pts]))
    return JointReference(tuple(msg.joint_names), t, pos, _field_array(pts, "velocities", n),
                          _field_array(pts, "accelerations", n),
                          effort=_field_array(pts, "effort", n))


def joint_state_msg(names: tuple[str, ...], stamp_s: float, q: np.ndarray, qd: np.ndarray,
                    effort: np.ndarray) -> JointState:
    """JointState with position rad, velocity rad/s, effort N m, stamped at ``stamp_s`` (s)."""
    msg = JointState()
    msg.header.stamp = seconds_to_time(stamp_s)
    msg.name = list(names)
    msg.position = q.tolist()
    msg.velocity = qd.tolist()
    msg.effort = effort.tolist()
    return msg


def normal_equations_to_msg(state: NormalEquations) -> Float64MultiArray:
    """Float64MultiArray of the hybrid identification's data (the learner's state file): 2-D,
    dim 0 ``blocks`` (the base, then one per run), dim 1 labelled ``<body>;<joints>`` (see
    :class:`~robot_path.parametric.NormalEquations`); ``data_offset`` = newest iteration."""
    blocks = state.blocks
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label="blocks", size=blocks.shape[0], stride=blocks.size),
        MultiArrayDimension(label=state.label(), size=blocks.shape[1], stride=blocks.shape[1])]
    msg.layout.data_offset = max(state.iteration, 0)
    msg.data = blocks.ravel().tolist()
    return msg


def msg_to_normal_equations(msg: Float64MultiArray) -> NormalEquations:
    """Inverse of :func:`normal_equations_to_msg`; raises ParametricError on a bad layout."""
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].label != "blocks":
        raise ParametricError("normal equations need a 2-D layout with dim 0 'blocks'")
    data = np.asarray(msg.data, dtype=float)
    if dims[0].size * dims[1].size != data.size:
        raise ParametricError(f"normal equations hold {data.size} values, layout says "
                              f"{dims[0].size} x {dims[1].size}")
    return NormalEquations.from_label(dims[1].label,
                                      data.reshape(dims[0].size, dims[1].size))
