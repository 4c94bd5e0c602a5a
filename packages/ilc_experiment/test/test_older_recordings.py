"""Recordings of both correction forms: the current one (one ilc_interfaces/msg/ModelCorrection
per learning step) and the older two-topic one (alpha as std_msgs/Float64MultiArray on
ilc/model_correction, the identification on ilc/identified_parameters), written by the
recorder's own bag writer. read_run, recorded_corrections and ``--resume`` read both alike; the
resumed nodes' state files hold the newest complete run's step as their ``correction`` entry.
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ilc_experiment.bag_report import read_run, recorded_corrections
from ilc_experiment.resume import LEARNER_STATE, PLANNER_STATE, SIM_STATE, resume_point
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_recording.bag_io import BagError, BagReader, BagWriter, run_metadata
from ilc_ros_common.conversions import joint_state_msg, reference_to_msg
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.state_file import (
    CORRECTION_ENTRY,
    NORMAL_EQUATIONS_ENTRY,
    load_state,
    load_states,
    save_states,
)
from robot_path.model_correction import ModelCorrection
from robot_path.parametric import PAYLOAD_NAMES, ParametricCorrection
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

JOINTS = ("shoulder", "elbow")
TRAJ, JS, CORR = "/joint_trajectory_controller/joint_trajectory", "/joint_states", \
    "/ilc/model_correction"
IDENT, DIAG = "/ilc/identified_parameters", "/diagnostics"
S_NS = 1_000_000_000


def step(k: int, hybrid: bool) -> ModelCorrection:
    s = np.linspace(0.0, 1.0, 5)
    alpha = PathCorrection(s, np.column_stack([s, -s]) * (k + 1) + 0.125, JOINTS, k)
    ident = (ParametricCorrection(JOINTS, "link2", np.arange(10.0) + k, np.array([0.1, 0.2]),
                                  np.array([0.3, 0.4]), np.array([0.01, 0.02 * k]), k)
             if hybrid else None)
    return ModelCorrection(alpha, ident)


def older_form(mc: ModelCorrection) -> tuple[Float64MultiArray, Float64MultiArray | None]:
    """The two messages the learner published for a step before the single message."""
    a = mc.alpha
    m, n = a.alpha.shape
    alpha = Float64MultiArray()
    alpha.layout.dim = [MultiArrayDimension(label="s", size=m, stride=m * (n + 1)),
                        MultiArrayDimension(label=",".join(["s", *JOINTS]), size=n + 1,
                                            stride=n + 1)]
    alpha.layout.data_offset = a.iteration
    alpha.data = np.column_stack([a.s, a.alpha]).ravel().tolist()
    p = mc.identified
    if p is None:
        return alpha, None
    labels = [f"{p.payload_body}:{x}" for x in PAYLOAD_NAMES]
    labels += [f"{kind}:{j}" for kind in ("coulomb", "viscous", "armature") for j in JOINTS]
    ident = Float64MultiArray(data=p.vector().tolist())
    ident.layout.dim = [MultiArrayDimension(label=",".join(labels), size=16, stride=16)]
    ident.layout.data_offset = p.iteration
    return alpha, ident


def write_run(bag_dir, k: int, *, older: bool, hybrid: bool, complete: bool = True) -> None:
    """Run k as the recorder writes it: reference, 1 kHz joint states, the learning step."""
    start = 10.0 * (k + 1)
    t = np.linspace(0.0, 0.2, 11)
    q = np.column_stack([np.sin(t), np.cos(t)])
    ref = reference_to_msg(JointReference(JOINTS, t, q, effort=q))
    ref.header.stamp.sec = int(start)
    meta = run_metadata("unit", k, "v1", end_reason="correction", complete=str(complete).lower())
    t0 = int(start) * S_NS
    with BagWriter(bag_dir / f"run_{k:03d}.mcap", metadata=meta) as w:
        w.add_topic(DIAG, "diagnostic_msgs/msg/DiagnosticArray")
        w.write_message(TRAJ, ref, t0)
        for i in range(260):
            qi = np.array([np.sin(i * 1e-3), np.cos(i * 1e-3)])
            w.write_message(JS, joint_state_msg(JOINTS, start + i * 1e-3, qi, qi, qi),
                            t0 + i * 1_000_000)
        mc = step(k, hybrid)
        if older:
            alpha, ident = older_form(mc)
            w.add_topic(IDENT, "std_msgs/msg/Float64MultiArray")
            if ident is not None:
                w.write_message(IDENT, ident, t0 + 300_000_000)
            w.write_message(CORR, alpha, t0 + 310_000_000)
        else:
            w.write_message(CORR, model_correction_to_msg(mc, start + 0.31), t0 + 310_000_000)
        w.write_message(DIAG, DiagnosticArray(), t0 + 320_000_000)


def assert_same(got: ModelCorrection, want: ModelCorrection) -> None:
    assert got.iteration == want.iteration and got.joint_names == want.joint_names
    np.testing.assert_array_equal(got.alpha.s, want.alpha.s)
    np.testing.assert_array_equal(got.alpha.alpha, want.alpha.alpha)
    assert (got.identified is None) == (want.identified is None)
    if want.identified is not None:
        assert got.identified.payload_body == want.identified.payload_body
        np.testing.assert_array_equal(got.identified.vector(), want.identified.vector())


@pytest.mark.parametrize("older", [True, False], ids=["older-form", "current"])
@pytest.mark.parametrize("hybrid", [True, False], ids=["hybrid", "alpha"])
def test_both_forms_read_back_as_the_same_learning_steps(tmp_path, older, hybrid):
    for k in range(2):
        write_run(tmp_path, k, older=older, hybrid=hybrid)
    for k in range(2):
        path = tmp_path / f"run_{k:03d}.mcap"
        with BagReader(path) as bag:
            (rec,) = recorded_corrections(bag)
        assert rec.log_time_ns == int(10 * (k + 1)) * S_NS + 310_000_000
        assert rec.stamp_s == pytest.approx(10.0 * (k + 1) + 0.31, abs=1e-9)
        assert_same(rec.correction, step(k, hybrid))
        run = read_run(path)
        assert run.iteration == k and run.run.t.size > 200
        assert_same(run.correction, step(k, hybrid))


def test_an_older_form_alpha_without_its_identification_is_alpha_only(tmp_path):
    with BagWriter(tmp_path / "run_000.mcap") as w:
        alpha, ident = older_form(step(3, hybrid=True))
        ident.layout.data_offset = 2  # the identification of another run
        w.write_message(IDENT, ident, 1)
        w.write_message(CORR, alpha, 2)
    with BagReader(tmp_path / "run_000.mcap") as bag:
        (rec,) = recorded_corrections(bag)
    assert rec.correction.iteration == 3 and rec.correction.identified is None


def test_a_bad_recorded_step_names_the_file_and_the_message(tmp_path):
    path = tmp_path / "run_000.mcap"
    with BagWriter(path) as w:
        msg = model_correction_to_msg(step(0, hybrid=False))
        msg.alpha = msg.alpha[:-1]
        w.write_message(CORR, msg, 7)
    with BagReader(path) as bag, pytest.raises(BagError, match=r"run_000.mcap: the message on "
                                               r"'/ilc/model_correction' at 7 ns is not a valid "
                                               r"learning step: model correction alpha holds 9"):
        list(recorded_corrections(bag))
    other = tmp_path / "run_001.mcap"
    with BagWriter(other) as w:
        w.write_message(CORR, Clock(), 1)
    with BagReader(other) as bag, pytest.raises(BagError, match="recorded as rosgraph_msgs"):
        list(recorded_corrections(bag))


@pytest.mark.parametrize("older", [True, False], ids=["older-form", "current"])
def test_resume_writes_the_newest_complete_step_and_keeps_the_normal_equations(tmp_path, older):
    bags, states = tmp_path / "exp" / "bags", tmp_path / "exp" / "state"
    bags.mkdir(parents=True)
    for k in range(2):
        write_run(bags, k, older=older, hybrid=True)
    write_run(bags, 2, older=older, hybrid=True, complete=False)  # killed mid-run: not used
    equations = Float64MultiArray(data=[1.0, 2.0, 3.5])
    save_states(states / LEARNER_STATE, {CORRECTION_ENTRY: model_correction_to_msg(step(0, True)),
                                         NORMAL_EQUATIONS_ENTRY: equations})
    point = resume_point(tmp_path / "exp", states)
    assert point.last_correction == 1
    types = {CORRECTION_ENTRY: ModelCorrectionMsg, NORMAL_EQUATIONS_ENTRY: Float64MultiArray}
    planner = load_states(states / PLANNER_STATE, types)
    learner = load_states(states / LEARNER_STATE, types)
    assert list(planner) == [CORRECTION_ENTRY]
    for found in (planner, learner):
        assert_same(msg_to_model_correction(found[CORRECTION_ENTRY]), step(1, True))
    assert list(learner[NORMAL_EQUATIONS_ENTRY].data) == [1.0, 2.0, 3.5]  # kept as it was
    clock = load_state(states / SIM_STATE, Clock).clock
    # the newest recorded joint state (run 2's last, stamp 30.259 s) plus the 1 s margin
    assert (clock.sec, clock.nanosec) == (31, 259_000_000)
    assert point.sim_time_s == pytest.approx(31.259, abs=1e-9)
