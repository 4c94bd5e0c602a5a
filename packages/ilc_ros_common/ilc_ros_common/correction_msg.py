"""One learning step <-> ``ilc_interfaces/msg/ModelCorrection`` (imports messages, never rclpy).

Contract of ``ilc/model_correction`` (``ilc_interfaces/msg/ModelCorrection.msg``):

* ``header.stamp``: when the step was learned; ``iteration``: the run it was learned from (-1:
  none); ``joint_names``: the model joints (n), the column order of alpha and of the per-joint
  parameters.
* ``s`` (M >= 2, strictly increasing in [0, 1]) and ``alpha`` (M x n, row-major, N m): the
  correction alpha(s).
* ``identified`` true (hybrid mode): ``payload_body``, ``payload`` (10: m, m c, I about the body
  origin, in that pinocchio frame), ``coulomb`` (N m), ``viscous`` (N m s/rad) and ``armature``
  (kg m^2), n each, identified after the same run. False: ``payload_body`` is empty and the
  parameters are zeros of those sizes, so that no ``float64[]`` is ever empty (Fast CDR pads an
  empty one where rosbags and the MCAP decoders do not, and they would misread the message).
  Read back, empty parameter arrays are accepted as well.

:func:`msg_to_model_correction` reads any object with these attributes (an rclpy message, or one
decoded from a recording), so replay, resume and the reports share it with the nodes.

Older recordings carry a learning step in a two-topic form, read here only (:class:`LegacyJoin`):

* alpha as ``std_msgs/msg/Float64MultiArray`` on ``ilc/model_correction``: ``dim[0]`` labelled
  ``s`` (size M), ``dim[1]`` labelled ``s,<joint_1>,...,<joint_n>`` (size n + 1), row-major data
  ``[s, alpha_1 .. alpha_n]`` per path sample (N m), ``layout.data_offset`` = the iteration;
* in hybrid mode, published before it, the identified parameters as a ``Float64MultiArray`` on
  ``ilc/identified_parameters``: one dimension whose label lists the entries (``<body>:m`` ..
  ``<body>:izz``, then ``coulomb:<joint>``, ``viscous:<joint>``, ``armature:<joint>``),
  ``data_offset`` = the iteration.
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection, ParametricError
from robot_path.path_correction import CorrectionError, PathCorrection
from robot_path.stamps import from_ns, ns_from_sec_nanosec, sec_nanosec, to_ns

from ilc_ros_common.topics import CORRECTION_TYPE

#: ROS type name of the message, as recordings and ``ros2 topic`` name it.
MODEL_CORRECTION_TYPE = CORRECTION_TYPE

#: Type of both topics of the older two-topic form.
LEGACY_TYPE = "std_msgs/msg/Float64MultiArray"
#: The identified parameters' own topic of the older form (as recorded: absolute).
LEGACY_IDENTIFIED_TOPIC = "/ilc/identified_parameters"
INT32_MIN, INT32_MAX = -(2 ** 31), 2 ** 31 - 1
_PARAMETER_FIELDS = ("payload", "coulomb", "viscous", "armature")


def _doubles(values: np.ndarray) -> array.array:
    """``float64[]`` field value of an array (one copy, no per-element Python check)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def model_correction_to_msg(mc: ModelCorrection, stamp_s: float = 0.0) -> ModelCorrectionMsg:
    """The message of one learning step, stamped ``stamp_s`` (s, ROS time)."""
    if not math.isfinite(stamp_s) or stamp_s < 0:
        raise CorrectionError(f"model correction stamp must be a finite time >= 0 s, got "
                              f"{stamp_s}")
    if not INT32_MIN <= mc.iteration <= INT32_MAX:
        raise CorrectionError(f"model correction iteration {mc.iteration} does not fit int32")
    msg = ModelCorrectionMsg()
    sec, nanosec = sec_nanosec(to_ns(stamp_s))
    msg.header.stamp = Time(sec=int(sec), nanosec=int(nanosec))
    msg.iteration = int(mc.iteration)
    msg.joint_names = list(mc.joint_names)
    msg.s = _doubles(mc.alpha.s)
    msg.alpha = _doubles(mc.alpha.alpha.ravel())
    ident = mc.identified
    msg.identified = ident is not None
    if ident is None:
        n = len(mc.joint_names)
        for name, size in zip(_PARAMETER_FIELDS, (10, n, n, n)):
            setattr(msg, name, _doubles(np.zeros(size)))
    else:
        msg.payload_body = ident.payload_body
        for name in _PARAMETER_FIELDS:
            setattr(msg, name, _doubles(getattr(ident, name)))
    return msg


def msg_stamp_s(msg) -> float:
    """``header.stamp`` of a model correction message, s."""
    stamp = msg.header.stamp
    return float(from_ns(ns_from_sec_nanosec(stamp.sec, stamp.nanosec)))


def msg_to_model_correction(msg) -> ModelCorrection:
    """The learning step a message holds.

    Raises :class:`CorrectionError` on bad joints or alpha (sizes, non-finite values, path grid)
    and :class:`ParametricError` on a bad identification; the message names what is wrong.
    """
    names = tuple(str(n) for n in msg.joint_names)
    if not names:
        raise CorrectionError("model correction names no joints")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise CorrectionError(f"model correction names joints {dup} more than once")
    s = np.asarray(msg.s, dtype=float)
    alpha = np.asarray(msg.alpha, dtype=float)
    m, n = s.size, len(names)
    if alpha.size != m * n:
        raise CorrectionError(f"model correction alpha holds {alpha.size} values, expected "
                              f"{m} path samples x {n} joints = {m * n}")
    iteration = int(msg.iteration)
    path = PathCorrection(s, alpha.reshape(m, n), names, iteration)
    if not msg.identified:
        filled = [f for f in _PARAMETER_FIELDS if np.any(np.asarray(getattr(msg, f)) != 0)]
        if msg.payload_body:
            filled.insert(0, "payload_body")
        if filled:
            raise ParametricError(f"model correction is not identified but holds {filled}")
        return ModelCorrection(path)
    body = str(msg.payload_body)
    if not body:
        raise ParametricError("identified model correction names no payload_body")
    values = {f: np.asarray(getattr(msg, f), dtype=float) for f in _PARAMETER_FIELDS}
    for field, size in (("payload", 10), ("coulomb", n), ("viscous", n), ("armature", n)):
        if values[field].size != size:
            raise ParametricError(f"identified {field} holds {values[field].size} values, "
                                  f"expected {size}" + ("" if field == "payload"
                                                        else f" (one per joint of {list(names)})"))
        bad = np.flatnonzero(~np.isfinite(values[field]))
        if bad.size:
            k = int(bad[0])
            what = f"entry {k}" if field == "payload" else f"joint '{names[k]}'"
            raise ParametricError(f"identified {field} of {what} is not finite "
                                  f"({values[field][k]})")
    ident = ParametricCorrection(names, body, values["payload"], values["coulomb"],
                                 values["viscous"], values["armature"], iteration)
    return ModelCorrection(path, ident)


# ------------------------------------------------------------------ the older two-topic form

def legacy_alpha(msg) -> PathCorrection:
    """alpha of an older-form ``Float64MultiArray`` (module docstring); raises CorrectionError."""
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].label != "s":
        raise CorrectionError("model correction needs a 2-D layout with dim[0].label 's' "
                              f"(got {[d.label for d in dims]})")
    cols = dims[1].label.split(",")
    if cols[0] != "s" or len(cols) != dims[1].size or dims[1].size < 2:
        raise CorrectionError(f"model correction dim[1] label '{dims[1].label}' must list 's' and "
                              f"the joint names ({dims[1].size} columns)")
    m, w = int(dims[0].size), int(dims[1].size)
    data = np.asarray(msg.data, dtype=float)
    if data.size != m * w:
        raise CorrectionError(f"model correction holds {data.size} values, layout says {m}x{w}")
    table = data.reshape(m, w)
    return PathCorrection(table[:, 0], table[:, 1:], tuple(cols[1:]),
                          int(msg.layout.data_offset))


def legacy_identified(msg) -> ParametricCorrection:
    """Identified parameters of an older-form ``Float64MultiArray``; raises ParametricError."""
    dims = msg.layout.dim
    if len(dims) != 1:
        raise ParametricError(f"identified parameters need a 1-D layout, got {len(dims)} "
                              "dimensions")
    data = np.asarray(msg.data, dtype=float)
    if int(dims[0].size) != data.size:
        raise ParametricError(f"identified parameters hold {data.size} values, layout says "
                              f"{dims[0].size}")
    return ParametricCorrection.from_labels(dims[0].label.split(","), data,
                                            int(msg.layout.data_offset))


class LegacyJoin:
    """Joins the older form's two topics into learning steps, message by message in log-time
    order: an identification is kept until the alpha of its iteration comes."""

    def __init__(self) -> None:
        self._identified: dict[int, ParametricCorrection] = {}

    def take(self, topic: str, msg) -> ModelCorrection | None:
        """The learning step an older-form message on ``topic`` (as recorded) completes: None
        for an identification, the step for an alpha. Raises CorrectionError /
        ParametricError."""
        if "/" + topic.lstrip("/") == LEGACY_IDENTIFIED_TOPIC:
            ident = legacy_identified(msg)
            self._identified[ident.iteration] = ident
            return None
        alpha = legacy_alpha(msg)
        ident = self._identified.get(alpha.iteration)
        if ident is not None and tuple(ident.joint_names) != tuple(alpha.joint_names):
            ident = None  # not this correction's identification
        return ModelCorrection(alpha, ident)
