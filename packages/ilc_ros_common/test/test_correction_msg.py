"""correction_msg: one learning step <-> ilc_interfaces/msg/ModelCorrection, in memory, as CDR
and over real DDS (the message type built from packages/ilc_interfaces by ``make install``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_ros_common.correction_msg import (
    MODEL_CORRECTION_TYPE,
    legacy_alpha,
    model_correction_to_msg,
    msg_stamp_s,
    msg_to_model_correction,
)
from ilc_ros_common.testing import wait_until
from ilc_ros_common.topics import CORRECTION_QOS, CORRECTION_TOPIC
from rclpy.serialization import deserialize_message, serialize_message
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import ParametricCorrection, ParametricError
from robot_path.path_correction import CorrectionError, PathCorrection
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

DOMAIN_ID = 73
NAMES = ("shoulder", "elbow", "wrist")


def _alpha(iteration: int = 4, m: int = 5) -> PathCorrection:
    rng = np.random.default_rng(iteration)
    s = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.01, 0.99, m - 2)]))
    return PathCorrection(s, rng.normal(size=(m, len(NAMES))), NAMES, iteration)


def _identified(iteration: int = 4) -> ParametricCorrection:
    rng = np.random.default_rng(100 + iteration)
    return ParametricCorrection(NAMES, "wrist_link", rng.normal(size=10), rng.uniform(size=3),
                                rng.uniform(size=3), rng.uniform(size=3), iteration)


def _assert_same(back: ModelCorrection, mc: ModelCorrection) -> None:
    assert back.iteration == mc.iteration and back.joint_names == mc.joint_names
    np.testing.assert_array_equal(back.alpha.s, mc.alpha.s)
    np.testing.assert_array_equal(back.alpha.alpha, mc.alpha.alpha)
    if mc.identified is None:
        assert back.identified is None
        return
    assert back.identified is not None
    assert back.identified.payload_body == mc.identified.payload_body
    assert back.identified.iteration == mc.iteration
    np.testing.assert_array_equal(back.identified.vector(), mc.identified.vector())


def test_type_name_is_the_interface_package_type():
    assert MODEL_CORRECTION_TYPE == "ilc_interfaces/msg/ModelCorrection"
    assert ModelCorrectionMsg.__module__.startswith("ilc_interfaces.msg")
    assert CORRECTION_TOPIC == "ilc/model_correction"


@pytest.mark.parametrize("hybrid", [False, True])
def test_round_trip_is_exact_in_memory_and_as_cdr(hybrid):
    mc = ModelCorrection(_alpha(), _identified() if hybrid else None)
    msg = model_correction_to_msg(mc, stamp_s=12.345678901)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345678901)
    assert msg.iteration == 4 and list(msg.joint_names) == list(NAMES)
    assert msg.identified is hybrid and len(msg.alpha) == 5 * 3
    # row-major: alpha[k * n + j] is path sample k, joint j
    assert msg.alpha[1 * 3 + 2] == mc.alpha.alpha[1, 2]
    if not hybrid:  # zeros, not empty: no float64[] is empty (Fast CDR pads empty ones)
        assert msg.payload_body == "" and list(msg.payload) == [0.0] * 10
        assert list(msg.armature) == [0.0] * 3
    _assert_same(msg_to_model_correction(msg), mc)
    wire = deserialize_message(serialize_message(msg), ModelCorrectionMsg)
    assert msg_stamp_s(wire) == pytest.approx(12.345678901, abs=1e-9)
    _assert_same(msg_to_model_correction(wire), mc)


def test_zero_correction_keeps_iteration_minus_one():
    mc = ModelCorrection(PathCorrection.zero(NAMES))
    back = msg_to_model_correction(model_correction_to_msg(mc))
    assert back.iteration == -1 and back.alpha.norm() == 0.0


def _msg(**changes) -> ModelCorrectionMsg:
    msg = model_correction_to_msg(ModelCorrection(_alpha(), _identified()))
    for name, value in changes.items():
        setattr(msg, name, value)
    return msg


@pytest.mark.parametrize(("changes", "error", "match"), [
    ({"joint_names": []}, CorrectionError, "names no joints"),
    ({"joint_names": ["a", "b", "a"]}, CorrectionError, r"joints \['a'\] more than once"),
    ({"alpha": [0.0] * 14}, CorrectionError, "alpha holds 14 values, expected 5 path samples x "
                                             "3 joints = 15"),
    ({"s": [0.0, 0.5, 0.4, 0.8, 1.0]}, CorrectionError, "increase strictly"),
    ({"alpha": [float("nan")] + [0.0] * 14}, CorrectionError,
     "alpha of joint 'shoulder' at path sample 0"),
    ({"payload": [1.0] * 9}, ParametricError, "identified payload holds 9 values, expected 10"),
    ({"viscous": [0.1, 0.2]}, ParametricError,
     r"identified viscous holds 2 values, expected 3 \(one per joint"),
    ({"coulomb": [0.1, float("inf"), 0.2]}, ParametricError,
     "identified coulomb of joint 'elbow' is not finite"),
    ({"payload_body": ""}, ParametricError, "names no payload_body"),
])
def test_bad_messages_are_rejected_naming_what_is_wrong(changes, error, match):
    with pytest.raises(error, match=match):
        msg_to_model_correction(_msg(**changes))


def test_alpha_mode_message_must_not_carry_parameters():
    msg = model_correction_to_msg(ModelCorrection(_alpha()))
    msg.coulomb = [0.1, 0.2, 0.3]
    with pytest.raises(ParametricError, match=r"not identified but holds \['coulomb'\]"):
        msg_to_model_correction(msg)
    msg.coulomb, msg.payload_body = [], "tool0"
    with pytest.raises(ParametricError, match=r"not identified but holds \['payload_body'\]"):
        msg_to_model_correction(msg)
    msg.payload, msg.coulomb, msg.viscous, msg.armature, msg.payload_body = [], [], [], [], ""
    assert msg_to_model_correction(msg).identified is None  # empty parameters: accepted too


@pytest.mark.parametrize("hybrid", [False, True])
def test_other_cdr_readers_read_the_message_as_rclpy_wrote_it(hybrid):
    """rosbags (and any CDR reader that does not pad empty sequences) decodes the bytes rclpy
    serializes, from the full definition a recording holds."""
    from ilc_recording.msg_definitions import full_definition
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(full_definition(MODEL_CORRECTION_TYPE),
                                      MODEL_CORRECTION_TYPE))
    mc = ModelCorrection(_alpha(), _identified() if hybrid else None)
    got = store.deserialize_cdr(serialize_message(model_correction_to_msg(mc, 2.0)),
                                MODEL_CORRECTION_TYPE)
    _assert_same(msg_to_model_correction(got), mc)


def test_bad_stamp_or_iteration_is_rejected():
    mc = ModelCorrection(_alpha())
    with pytest.raises(CorrectionError, match="stamp must be a finite time"):
        model_correction_to_msg(mc, float("nan"))
    big = ModelCorrection(_alpha(iteration=2 ** 31))
    with pytest.raises(CorrectionError, match="does not fit int32"):
        model_correction_to_msg(big)


def test_round_trip_over_dds(make_ros):
    """Published on ilc/model_correction by one node, taken by another on its own context."""
    pub_side, sub_side = make_ros(), make_ros()
    sender = pub_side.add(rclpy.create_node("correction_sender", context=pub_side.context))
    receiver = sub_side.add(rclpy.create_node("correction_receiver", context=sub_side.context))
    got: list[ModelCorrectionMsg] = []
    receiver.create_subscription(ModelCorrectionMsg, CORRECTION_TOPIC, got.append,
                                 CORRECTION_QOS)
    pub = sender.create_publisher(ModelCorrectionMsg, CORRECTION_TOPIC, CORRECTION_QOS)
    mc = ModelCorrection(_alpha(iteration=7), _identified(iteration=7))
    pub.publish(model_correction_to_msg(mc, stamp_s=3.5))  # transient local: a late match gets it
    wait_until(lambda: got, 20.0, "the model correction over DDS", sub_side)
    assert msg_stamp_s(got[0]) == 3.5
    _assert_same(msg_to_model_correction(got[0]), mc)


def test_older_form_decoders_name_what_is_wrong():
    from ilc_ros_common.correction_msg import LegacyJoin, legacy_alpha, legacy_identified
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    def array(dims, data, offset=2):
        msg = Float64MultiArray(data=data)
        msg.layout.dim = [MultiArrayDimension(label=lb, size=n) for lb, n in dims]
        msg.layout.data_offset = offset
        return msg

    good = array([("s", 2), ("s,a", 2)], [0.0, 1.5, 1.0, 2.5])
    alpha = legacy_alpha(good)
    assert alpha.iteration == 2 and alpha.joint_names == ("a",)
    np.testing.assert_array_equal(alpha.alpha, [[1.5], [2.5]])
    with pytest.raises(CorrectionError, match=r"2-D layout with dim\[0\].label 's'"):
        legacy_alpha(array([("t", 2), ("s,a", 2)], [0.0] * 4))
    with pytest.raises(CorrectionError, match="must list 's' and the joint names"):
        legacy_alpha(array([("s", 2), ("a", 1)], [0.0] * 2))
    with pytest.raises(CorrectionError, match="holds 3 values, layout says 2x2"):
        legacy_alpha(array([("s", 2), ("s,a", 2)], [0.0] * 3))
    with pytest.raises(ParametricError, match="1-D layout, got 2"):
        legacy_identified(good)
    with pytest.raises(ParametricError, match="hold 3 values, layout says 4"):
        legacy_identified(array([("x,y,z,w", 4)], [0.0] * 3))
    join = LegacyJoin()  # an identification waits for the alpha of its iteration
    labels = [f"tool0:{p}" for p in ("m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz",
                                     "iyz", "izz")] + ["coulomb:a", "viscous:a", "armature:a"]
    assert join.take("/ilc/identified_parameters",
                     array([(",".join(labels), 13)], list(np.arange(13.0)))) is None
    step = join.take("/ilc/model_correction", good)
    assert step.identified is not None and step.identified.armature.tolist() == [12.0]


# --- the older form's alpha: layouts and contents -------------------------------------------

def _correction_msg(dims, data, offset=1) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=lab, size=size, stride=0) for lab, size in dims]
    msg.layout.data_offset = offset
    msg.data = [float(v) for v in data]
    return msg


GOOD_DATA = [0.0, 1.0, 2.0, 1.0, 3.0, 4.0]  # two rows: s, shoulder, elbow


def test_older_form_alpha_of_a_valid_message():
    corr = legacy_alpha(_correction_msg([("s", 2), ("s,shoulder,elbow", 3)], GOOD_DATA))
    np.testing.assert_array_equal(corr.alpha, [[1.0, 2.0], [3.0, 4.0]])


@pytest.mark.parametrize("dims, data, message", [
    ([("s", 6)], GOOD_DATA, r"needs a 2-D layout with dim\[0\]\.label 's' \(got \['s'\]\)"),
    ([], [], r"needs a 2-D layout .*\(got \[\]\)"),
    ([("s", 1), ("s,shoulder,elbow", 3), ("x", 2)], GOOD_DATA,
     r"2-D layout .*\(got \['s', 's,shoulder,elbow', 'x'\]\)"),
    ([("t", 2), ("s,shoulder,elbow", 3)], GOOD_DATA,
     r"dim\[0\]\.label 's' \(got \['t', 's,shoulder,elbow'\]\)"),
    ([("s", 2), ("q,shoulder,elbow", 3)], GOOD_DATA,
     r"dim\[1\] label 'q,shoulder,elbow' must list 's' and the joint names \(3 columns\)"),
    ([("s", 2), ("s,shoulder", 3)], GOOD_DATA,
     r"dim\[1\] label 's,shoulder' must list 's' and the joint names \(3 columns\)"),
    ([("s", 3), ("s,shoulder,elbow", 2)], GOOD_DATA,
     r"dim\[1\] label 's,shoulder,elbow' must list 's' .*\(2 columns\)"),
    ([("s", 6), ("s", 1)], GOOD_DATA, r"dim\[1\] label 's' must list 's' .*\(1 columns\)"),
    ([("s", 3), ("s,shoulder,elbow", 3)], GOOD_DATA,
     r"holds 6 values, layout says 3x3"),
    ([("s", 2), ("s,shoulder,elbow", 3)], GOOD_DATA[:-1],
     r"holds 5 values, layout says 2x3"),
])
def test_older_form_alpha_rejects_malformed_layouts(dims, data, message):
    with pytest.raises(CorrectionError, match=message):
        legacy_alpha(_correction_msg(dims, data))


def test_older_form_alpha_rejects_bad_contents_by_joint():
    data = list(GOOD_DATA)
    data[5] = math.nan  # elbow at the second sample
    with pytest.raises(CorrectionError, match=r"alpha of joint 'elbow' at path sample 1"):
        legacy_alpha(_correction_msg([("s", 2), ("s,shoulder,elbow", 3)], data))
    data = [0.5, 1.0, 2.0, 0.2, 3.0, 4.0]  # s decreasing
    with pytest.raises(CorrectionError, match="increase strictly"):
        legacy_alpha(_correction_msg([("s", 2), ("s,shoulder,elbow", 3)], data))
