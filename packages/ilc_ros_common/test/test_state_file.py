"""state_file: one file of named CDR messages per node, written atomically, read back typed."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from ilc_interfaces.msg import ModelCorrection as ModelCorrectionMsg
from ilc_ros_common.correction_msg import model_correction_to_msg, msg_to_model_correction
from ilc_ros_common.state_file import (
    CORRECTION_ENTRY,
    MAGIC,
    NORMAL_EQUATIONS_ENTRY,
    StateFileError,
    load_state,
    load_states,
    save_state,
    save_states,
    update_states,
)
from robot_path.model_correction import ModelCorrection
from robot_path.path_correction import PathCorrection
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

NAMES = ("shoulder", "elbow")


def _correction(iteration: int) -> ModelCorrectionMsg:
    alpha = PathCorrection(np.linspace(0, 1, 4), np.arange(8.0).reshape(4, 2) * iteration,
                           NAMES, iteration)
    return model_correction_to_msg(ModelCorrection(alpha), stamp_s=1.5)


def test_a_node_keeps_its_correction_and_normal_equations_in_one_file(tmp_path):
    path = tmp_path / "state" / "ilc_learner.state"
    blocks = Float64MultiArray(data=np.random.default_rng(1).normal(size=50).tolist())
    save_states(path, {"correction": _correction(3), "normal_equations": blocks})
    assert path.read_bytes().startswith(MAGIC)
    assert sorted(p.name for p in path.parent.iterdir()) == ["ilc_learner.state"]  # no .tmp
    back = load_states(path, {"correction": ModelCorrectionMsg,
                              "normal_equations": Float64MultiArray})
    mc = msg_to_model_correction(back["correction"])
    assert mc.iteration == 3
    np.testing.assert_array_equal(mc.alpha.alpha, np.arange(8.0).reshape(4, 2) * 3)
    assert list(back["normal_equations"].data) == list(blocks.data)  # bit for bit
    # names the file does not hold are left out; entries not asked for are ignored
    only = load_states(path, {"correction": ModelCorrectionMsg, "clock": Clock})
    assert list(only) == ["correction"]


def test_update_replaces_one_entry_and_keeps_the_others_bit_for_bit(tmp_path):
    """What --resume does to the learner's file: a new correction, the same normal equations."""
    path = tmp_path / "ilc_learner.state"
    blocks = Float64MultiArray(data=[0.1, 0.2, float("nan")])
    save_states(path, {CORRECTION_ENTRY: _correction(1), NORMAL_EQUATIONS_ENTRY: blocks})
    kept = path.read_bytes().split(b"std_msgs/msg/Float64MultiArray")[1]
    update_states(path, {CORRECTION_ENTRY: _correction(4)})
    assert path.read_bytes().endswith(kept)
    back = load_states(path, {CORRECTION_ENTRY: ModelCorrectionMsg,
                              NORMAL_EQUATIONS_ENTRY: Float64MultiArray})
    assert back[CORRECTION_ENTRY].iteration == 4
    assert np.isnan(back[NORMAL_EQUATIONS_ENTRY].data[2])
    fresh = tmp_path / "new" / "topt_planner.state"  # no file yet: created
    update_states(fresh, {CORRECTION_ENTRY: _correction(2)})
    assert list(load_states(fresh, {CORRECTION_ENTRY: ModelCorrectionMsg})) == [CORRECTION_ENTRY]
    (tmp_path / "bad.state").write_bytes(b"junk")
    with pytest.raises(StateFileError, match="too short"):
        update_states(tmp_path / "bad.state", {CORRECTION_ENTRY: _correction(2)})


def test_missing_file_is_none_and_single_message_files_round_trip(tmp_path):
    assert load_states(tmp_path / "none.state", {"clock": Clock}) is None
    assert load_state(tmp_path / "none.state", Clock) is None
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 12, 500
    save_state(tmp_path / "robot_sim.state", msg)
    back = load_state(tmp_path / "robot_sim.state", Clock)
    assert (back.clock.sec, back.clock.nanosec) == (12, 500)
    save_state(tmp_path / "robot_sim.state", Clock())  # replaced, not appended
    assert load_state(tmp_path / "robot_sim.state", Clock).clock.sec == 0


def test_entry_of_another_type_is_an_error_not_a_misread(tmp_path):
    path = tmp_path / "planner.state"
    save_states(path, {"correction": Float64MultiArray(data=[1.0, 2.0])})
    with pytest.raises(StateFileError, match="holds 'correction' as a std_msgs/msg/"
                                             "Float64MultiArray, not a ilc_interfaces/msg/"):
        load_states(path, {"correction": ModelCorrectionMsg})
    save_states(path, {"clock": Clock()})
    with pytest.raises(StateFileError, match="holds no single Clock"):
        load_state(path, Clock)


@pytest.mark.parametrize(("content", "match"), [
    (b"", "too short to be a state file"),
    (b"\x00" * 40, "not a state file"),
    (MAGIC + (2).to_bytes(4, "little") + (0).to_bytes(4, "little"), "version 2, this reads 1"),
])
def test_bad_files_are_rejected_with_the_reason(tmp_path, content, match):
    path = tmp_path / "bad.state"
    path.write_bytes(content)
    with pytest.raises(StateFileError, match=match):
        load_states(path, {"clock": Clock})


def test_truncated_or_padded_files_are_rejected(tmp_path):
    path = tmp_path / "x.state"
    save_states(path, {"correction": _correction(1), "clock": Clock()})
    whole = path.read_bytes()
    for cut in (len(whole) - 1, len(whole) // 2, 20):
        path.write_bytes(whole[:cut])
        with pytest.raises(StateFileError, match=r"truncated|corrupt"):
            load_states(path, {"correction": ModelCorrectionMsg})
    path.write_bytes(whole + b"\x00")
    with pytest.raises(StateFileError, match="1 bytes after its 2 entries"):
        load_states(path, {"correction": ModelCorrectionMsg})


def test_sigkill_while_writing_leaves_the_old_state(tmp_path):
    """A writer killed between its writes never leaves a torn file: the last complete one stays
    readable (write to .tmp, fsync, rename)."""
    path = tmp_path / "learner.state"
    save_states(path, {"correction": _correction(1)})
    code = ("import sys, numpy as np\n"
            "from ilc_ros_common.state_file import save_states\n"
            "from std_msgs.msg import Float64MultiArray\n"
            "big = Float64MultiArray(data=np.zeros(2_000_000).tolist())\n"
            "print('ready', flush=True)\n"
            "while True: save_states(sys.argv[1], {'normal_equations': big})\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE,
                            text=True, env=dict(os.environ))
    try:
        assert proc.stdout.readline().strip() == "ready"
        for _ in range(20):
            found = load_states(path, {"correction": ModelCorrectionMsg,
                                       "normal_equations": Float64MultiArray})
            assert found is not None and len(found) == 1  # the old or the new file, whole
    finally:
        proc.kill()
        proc.wait(timeout=10)
    found = load_states(path, {"correction": ModelCorrectionMsg,
                               "normal_equations": Float64MultiArray})
    assert len(found) == 1
