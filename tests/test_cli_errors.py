"""Every command fails like a good CLI (issue 10, item 7): bad YAML, unknown scenario or robot,
wrong waypoint count, missing files, infeasible paths, unknown parameter names give one line on
stderr naming the file, parameter or joint, exit code 2, no traceback."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from ilc_experiment.experiment import main

CONFIG = Path(__file__).resolve().parents[1] / "packages" / "ilc_bringup" / "config"
PLANAR2 = (CONFIG / "planar2_payload.yaml").read_text()
WAYPOINTS = "waypoints: [-1.2, 0.3,  -0.4, -0.6,  0.5, 0.4,  1.2, -0.2]"
assert WAYPOINTS in PLANAR2


def scenario(tmp_path: Path, name: str, old: str, new: str) -> Path:
    assert old in PLANAR2
    f = tmp_path / f"{name}.yaml"
    f.write_text(PLANAR2.replace(old, new, 1))
    return f


CASES = {
    "bad_yaml": ("ros__parameters:", "ros__parameters: {", r"bad_yaml.yaml line \d+: not valid "
                                                            "YAML"),
    "unknown_robot": ("description: planar2 ", "description: planar3 ",
                      "unknown_robot.yaml: robot description 'planar3' is neither a shipped"),
    "waypoints": (WAYPOINTS, "waypoints: [-1.2, 0.3, -0.4]",
                  "waypoints.yaml: path.waypoints has 3 values, not a multiple of the 2 joints"),
    "missing_limits": ('limits: ""', "limits: /nonexistent/limits.yaml",
                       "missing_limits.yaml: limits file /nonexistent/limits.yaml does not exist"),
    "missing_urdf": ("description: planar2 ", "description: /nonexistent/arm.urdf ",
                     "robot description '/nonexistent/arm.urdf' is neither"),
    "out_of_limits": (WAYPOINTS, "waypoints: [0.0, 0.0, 0.0, 3.5]",
                      "out_of_limits.yaml: path.waypoints: no feasible plan (invalid_input: path "
                      "leaves the position limits of joint 'joint2'"),
    "infeasible": ("effort_scale: 0.95", "effort_scale: 0.1",
                   "infeasible.yaml: path.waypoints: no feasible plan (infeasible: "),
    "unknown_parameter": ("gamma3: 2.0", "gama3: 2.0",
                          "unknown parameter 'learner.gama3' (no node declares it, ROS would "
                          "ignore it); did you mean 'learner.gamma3'?"),
    "payload_body": ("payload_mass: 1.0", "payload_mass: 1.0\n      payload_body: tool9",
                     "plant.payload_body: 'tool9' is not a link of 'planar2' with the controlled "
                     "joints (links: ['base_link', 'link1', 'link2', 'tool0']); did you mean "
                     "'tool0'?"),
    "sensing": ("settle_time: 0.2", "settle_time: 0.2\n      joint_states_rate_hz: 300.0",
                "sim.joint_states_rate_hz = 300 Hz must divide the controller rate 1000 Hz"),
    "locked_joint": ("limits: \"\"", "limits: \"\"\n      joints: \"joint1 elbow\"",
                     "robot.joints names ['elbow'], which are not movable joints"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scenario_one_line_exit_2(tmp_path, capsys, case) -> None:
    old, new, expected = CASES[case]
    f = scenario(tmp_path, case, old, new)
    code = main(["--mode", "offline", "--scenario", str(f), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("ilc-experiment: "), err
    assert re.search(expected if case == "bad_yaml" else re.escape(expected), err), err


def test_unknown_scenario_names_the_closest(capsys) -> None:
    assert main(["--mode", "offline", "--scenario", "ur5_payload"]) == 2
    err = capsys.readouterr().err
    assert "scenario 'ur5_payload' is neither a file nor a shipped scenario" in err
    assert "did you mean 'ur5e_payload'?" in err and err.count("\n") == 1


def test_commands_print_no_traceback(tmp_path) -> None:
    """The installed console scripts, as a user runs them (also a node)."""
    f = scenario(tmp_path, "unknown_robot", "description: planar2 ", "description: planar3 ")
    bindir = Path(sys.executable).parent
    env = dict(os.environ)
    runs = [[str(bindir / "ilc-experiment"), "--mode", "offline", "--scenario", str(f)],
            [str(bindir / "robot_sim_node"), "--ros-args", "--params-file", str(f)],
            [str(bindir / "ilc-report"), str(tmp_path)]]
    for cmd in runs:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env,
                           cwd=tmp_path)
        assert p.returncode == 2, (cmd, p.stderr)
        assert "Traceback" not in p.stderr, p.stderr
        lines = [x for x in p.stderr.splitlines() if not x.startswith("[")]  # rcl's own logs
        assert len(lines) == 1, p.stderr


#: Checked before any work (processes, oracle, plan): (old, new, expected one-line message).
PREFLIGHT = {
    "learner_payload_body": ("payload_body: tool0           # the body the hybrid",
                             "payload_body: tool_0           # the body the hybrid",
                             "learner.payload_body: 'tool_0' is not a link of 'planar2'"),
    "unstable_gains": ("kd: [30.0, 15.0]", "kd: [30.0, 900.0]",
                       "controller.kp/kd of joint 'joint2' (300 N m/rad, 900 N m s/rad) are "
                       "unstable at controller.rate_hz 1000 Hz: the joint's inertia goes down to"),
    "kd_missing": ("kd: [30.0, 15.0]", "",
                   "controller.kd is missing: give both controller.kp and controller.kd, or "
                   "neither (gains from the model)"),
    "gain_count": ("kp: [600.0, 300.0]", "kp: [600.0, 300.0, 100.0]",
                   "parameter 'controller.kp' needs 2 values (one per joint), got 3"),
    "bandwidth": ("kp: [600.0, 300.0]\n      kd: [30.0, 15.0]", "bandwidth_hz: -1.0",
                  "controller.bandwidth_hz must be > 0 Hz, got -1"),
    "oracle_saturates": ("effort_scale: 0.95", "effort_scale: 1.0",
                         "the controller cannot follow even the true model's plan: on the plant "
                         "the oracle's plan (T* = "),
}


@pytest.mark.parametrize("case", sorted(PREFLIGHT))
def test_scenario_checked_before_any_work(tmp_path, case) -> None:
    """The installed ilc-experiment in ROS mode: a bad value is one line naming the parameter
    (or joint), exit 2, and no node was started, no recording written (the oracle case: its
    plan is checked before iteration 0)."""
    old, new, expected = PREFLIGHT[case]
    f = scenario(tmp_path, case, old, new)
    out = tmp_path / "out"
    cmd = [str(Path(sys.executable).parent / "ilc-experiment"), "--scenario", str(f), "--out",
           str(out), "--no-video"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path,
                       env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("ilc-experiment: "), p.stderr
    assert expected in p.stderr, p.stderr
    assert "ROS_DOMAIN_ID" not in p.stdout, p.stdout  # no node process started
    assert not (out / "bags").exists() and not (out / "logs").exists()


def test_gains_from_the_model_logged_and_in_the_summary(tmp_path) -> None:
    """No controller.kp/kd: gains from the model, printed, and in summary.json."""
    import json

    f = scenario(tmp_path, "model_gains", "kp: [600.0, 300.0]\n      kd: [30.0, 15.0]",
                 "bandwidth_hz: 3.0")
    out = tmp_path / "out"
    cmd = [str(Path(sys.executable).parent / "ilc-experiment"), "--mode", "offline",
           "--scenario", str(f), "--out", str(out), "--no-video", "--iterations", "1"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "controller gains kp/kd from the model (3 Hz, damping 1) at 1000 Hz: joint1 " \
        in p.stdout, p.stdout
    gains = json.loads((out / "summary.json").read_text())["gains"]
    assert gains["source"] == "model" and len(gains["kp"]) == 2 and min(gains["kp"]) > 0
