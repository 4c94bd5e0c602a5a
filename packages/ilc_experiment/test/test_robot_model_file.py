"""The robot model file: written after a hybrid experiment, read back exactly, merged by adding
normal equations, refused for another robot, and an experiment started from it plans iteration
0 with the identified parameters and goes on accumulating (real planner, MuJoCo plant)."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from ilc_experiment import robot_model_file as rmf
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import Scenario, load_scenario
from robot_path.params import path_from_params
from topt_planner.iteration_planner import IterationPlanner
from topt_planner.planner_params import planner_settings_from_params

EXPERIMENT = Path(sys.executable).with_name("ilc-experiment")
OTHER_PATH = [-1.0, 0.5, -0.2, -0.4, 0.7, 0.2, 1.1, -0.4]


def on_path(sc: Scenario, waypoints: list[float]) -> Scenario:
    params = dict(sc.params, **{"path.waypoints": waypoints})
    return Scenario(sc.file, params, sc.robot, path_from_params(params, sc.robot))


@pytest.fixture(scope="module")
def learned(tmp_path_factory) -> tuple[Path, rmf.RobotModelFile]:
    out = tmp_path_factory.mktemp("learn")
    r = subprocess.run([str(EXPERIMENT), "--mode", "offline", "--scenario", "planar2_payload",
                        "--iterations", "2", "--out", str(out), "--no-video", "--no-oracle"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"wrote robot model {out / rmf.MODEL_FILE}" in r.stdout
    return out, rmf.load(out)


def test_file_holds_parameters_std_and_provenance(learned) -> None:
    out, model = learned
    data = yaml.safe_load((out / rmf.MODEL_FILE).read_text())
    sc = load_scenario("planar2_payload")
    ident = model.identified(sc.robot)
    assert data["identified"]["labels"] == ident.labels()
    assert data["identified"]["values"] == ident.vector().tolist()
    std = np.asarray(data["identified"]["std"])
    assert std.shape == (16,) and (std > 0).all()
    assert 0.8 < ident.payload_mass < 1.2  # the plant carries 1 kg
    pv = data["provenance"]
    assert pv["runs"] == 2 and pv["scenarios"] == ["planar2_payload"]
    assert pv["paths"] == [np.ravel(sc.path.waypoints).tolist()]
    assert model.samples > 0 and (model.residual_std > 0).all()
    again = rmf.from_dict(data)  # exact round trip of the sufficient statistic
    assert np.array_equal(again.ata, model.ata) and np.array_equal(again.atb, model.atb)


def test_merge_adds_information(learned, tmp_path: Path) -> None:
    out, model = learned
    sc = on_path(load_scenario("planar2_payload"), OTHER_PATH)
    res = run_offline(sc, 2, with_oracle=False)
    other = rmf.model_after(sc, res)
    f = rmf.save(other, tmp_path / "other.yaml", sc.robot)
    merged = rmf.load([out, f])
    assert np.allclose(merged.ata, model.ata + other.ata)
    assert np.allclose(merged.atb, model.atb + other.atb)
    assert merged.samples == model.samples + other.samples
    assert merged.provenance.runs == 4 and len(merged.provenance.paths) == 2
    # more information: with the same residual, every parameter's standard deviation shrinks
    same = replace(merged, residual_std=model.residual_std)
    assert (rmf.parameter_std(same, sc.robot) <= rmf.parameter_std(model, sc.robot) * 1.0001
            ).all()


def test_started_from_model_plans_identified_and_accumulates(learned, tmp_path: Path) -> None:
    _, model = learned
    sc = on_path(load_scenario("planar2_payload"), OTHER_PATH)
    cold = run_offline(sc, 1, with_oracle=False).summary.iterations[0]
    start = rmf.start_with(model, sc)
    res = run_offline(sc, 2, with_oracle=False, identification=start.identification)
    warm = res.summary.iterations[0]
    assert cold.saturated_fraction > 0.1 and warm.saturated_fraction == 0.0
    assert warm.max_torque_ratio <= 1.0 < cold.max_torque_ratio
    after = rmf.model_after(sc, res, model)
    assert after.samples > model.samples and after.provenance.runs == 4
    assert np.allclose(after.ata - model.ata, res.identification.blocks[1:, 18:].sum(axis=0)
                       .reshape(16, 16))


def test_margin_keeps_torque_off_the_limits(learned) -> None:
    _, model = learned
    sc = on_path(load_scenario("planar2_payload"), OTHER_PATH)
    robot = sc.robot
    m1 = rmf.torque_margin(model, robot, sc.path, 1.0)
    m2 = rmf.torque_margin(model, robot, sc.path, 2.0)
    assert (m1 > 0).all() and np.allclose(m2, 2 * m1)
    assert not rmf.torque_margin(model, robot, sc.path, 0.0).any()
    with pytest.raises(ValueError, match="model_margin"):
        rmf.torque_margin(model, robot, sc.path, -1.0)
    settings = planner_settings_from_params(sc.params)
    ident = model.identified(robot)
    limit = settings.effort_scale * robot.limits.effort
    plain = IterationPlanner(robot, sc.path, settings).plan(0, None, ident)
    kept = IterationPlanner(robot, sc.path, settings, margin=m2).plan(0, None, ident)
    assert plain.ok and kept.ok and kept.duration > plain.duration
    peak = np.abs(kept.trajectory.effort).max(axis=0)
    assert (peak <= (limit - m2) * 1.01).all()
    assert (np.abs(plain.trajectory.effort).max(axis=0) > limit - m2).any()


def test_other_robot_refused_in_one_line(learned, tmp_path: Path) -> None:
    out, _ = learned
    r = subprocess.run([str(EXPERIMENT), "--mode", "offline", "--scenario", "ur5e_payload",
                        "--iterations", "1", "--out", str(tmp_path / "o"), "--no-video",
                        "--model-from", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert lines == [f"ilc-experiment: {out}: robot model refused: it is a model of robot "
                     "'planar2', not 'ur5e'"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: 1\nrobot: planar2\n")
    with pytest.raises(rmf.ModelFileError, match="malformed"):
        rmf.load(bad)
    with pytest.raises(rmf.ModelFileError, match="no robot model file"):
        rmf.load(tmp_path)
