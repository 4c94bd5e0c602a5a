"""``ilc-scenario new`` as a user runs it: a commented scenario file from a vendor URDF that
``ilc-experiment`` runs as written; bad input is one line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

BIN = Path(sys.executable).parent
Z1 = "package://example-robot-data/robots/z1_description/urdf/z1.urdf"


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / args[0]), *args[1:]], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_z1_scenario_runs_as_written(tmp_path) -> None:
    f = tmp_path / "z1.yaml"
    p = run("ilc-scenario", "new", "--robot", Z1, "--payload-mass", "1.5", "--seed", "4",
            "--iterations", "3", "--out", str(f), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    text = f.read_text()
    params = yaml.safe_load(text)["/**"]["ros__parameters"]
    assert params["robot"]["joints"] == "joint1 joint2 joint3 joint4 joint5 joint6"  # gripper
    assert "locked: ['jointGripper']" in text
    assert "missing: acceleration of ['joint1'" in text  # the URDF has no acceleration limits
    assert params["plant"]["payload_body"] == params["learner"]["payload_body"] == "link06"
    assert params["plant"]["payload_mass"] == 1.5
    kp, kd = np.array(params["controller"]["kp"]), np.array(params["controller"]["kd"])
    assert kp.shape == kd.shape == (6,) and (kp > 0).all() and (kd > 0).all()
    wp = np.array(params["path"]["waypoints"]).reshape(-1, 6)
    assert wp.shape == (3, 6)
    from robot_path.robot_model import load_robot

    lim = load_robot(Z1, joints=tuple(params["robot"]["joints"].split())).limits
    assert ((wp >= lim.lower) & (wp <= lim.upper)).all()
    assert params["sim"]["joint_states_rate_hz"] == 500.0 and params["sim"]["drop_rate"] > 0
    for section in params.values():  # ROS reads a list of one type only: floats, not ints
        for key, value in section.items():
            if isinstance(value, list):
                assert all(type(v) is float for v in value), (key, value)
            assert not isinstance(value, int) or key in ("seed", "iterations", "grid_samples",
                                                         "grid_intervals"), (key, value)
    out = tmp_path / "out"
    p = run("ilc-experiment", "--mode", "offline", "--scenario", str(f), "--out", str(out),
            "--no-video", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    recs = summary["iterations"]
    assert len(recs) == 3 and recs[-1]["max_torque_ratio"] <= 1.0
    assert abs(recs[-1]["duration_s"] / summary["oracle"]["duration_s"] - 1.0) < 0.005
    assert abs(recs[-1]["identified"]["payload_mass_kg"] - 1.5) < 0.1
    assert summary["gains"]["kp"] == kp.tolist()


def test_waypoints_file_and_joints(tmp_path) -> None:
    wf = tmp_path / "path.txt"
    wf.write_text("# rad\n0.0 0.5 -0.8\n0.6, 1.2, -1.4\n")
    f = tmp_path / "z1_3.yaml"
    p = run("ilc-scenario", "new", "--robot", Z1, "--joints", "joint1", "joint2", "joint3",
            "--waypoints-file", str(wf), "--out", str(f), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    params = yaml.safe_load(f.read_text())["/**"]["ros__parameters"]
    assert params["robot"]["joints"] == "joint1 joint2 joint3"
    assert params["robot"]["locked_positions"] == [0.0, 0.0, 0.0, 0.0]
    assert params["path"]["waypoints"] == [0.0, 0.5, -0.8, 0.6, 1.2, -1.4]
    assert params["plant"]["payload_body"] == "link03"


def test_bad_input_one_line_exit_2(tmp_path) -> None:
    wf = tmp_path / "path.txt"
    wf.write_text("0.0 0.5\n")
    cases = [
        (["--robot", "/nonexistent/arm.urdf"], "robot description '/nonexistent/arm.urdf' is"),
        (["--robot", Z1, "--joints", "joint1", "elbow"], "robot.joints names ['elbow']"),
        (["--robot", Z1, "--waypoints-file", str(wf)], "line 1: 2 values, the arm has 6"),
        (["--robot", Z1, "--waypoints", "1"], "--waypoints must be >= 2, got 1"),
    ]
    for args, expected in cases:
        p = run("ilc-scenario", "new", *args, "--out", str(tmp_path / "x.yaml"), cwd=tmp_path)
        assert p.returncode == 2, (args, p.stderr)
        assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1, p.stderr
        assert p.stderr.startswith("ilc-scenario: ") and expected in p.stderr, p.stderr
        assert not (tmp_path / "x.yaml").exists()


def test_limits_file_fills_the_missing_limits(tmp_path) -> None:
    """The Panda URDF lacks acceleration limits; a MoveIt-style limits file adds them, the
    fingers are locked and the payload goes on the last arm link."""
    panda = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
    limits = "package://robot_path/models/example_robot_data/panda_joint_limits.yaml"
    for extra, missing in (([], "missing: acceleration of ['panda_joint1'"),
                           (["--limits", limits], "none missing")):
        f = tmp_path / "panda.yaml"
        p = run("ilc-scenario", "new", "--robot", panda, *extra, "--out", str(f), cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        text = f.read_text()
        assert missing in text, text[:600]
        params = yaml.safe_load(text)["/**"]["ros__parameters"]
        assert params["robot"]["joints"].split() == [f"panda_joint{i}" for i in range(1, 8)]
        assert "panda_finger_joint1" in text.split("\n")[2]  # the locked fingers, named
        assert params["plant"]["payload_body"] == "panda_link7"
