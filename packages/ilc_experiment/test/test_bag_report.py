"""Report from logs (issue 5 item 5): ``ilc-report BAG_DIR`` rebuilds summary.json, the table and
the plots of a real ROS experiment (fixture ``recorded_experiment``) from its MCAP files alone.
"""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pytest
from ilc_experiment.bag_report import (
    ORACLE_DURATION_KEY,
    SCENARIO_PARAMS_KEY,
    main,
    read_run,
    recording_metadata,
    run_files,
)
from ilc_experiment.summary import ITERATION_KEYS, OracleRecord
from ilc_recording.bag_io import BagReader


def test_report_from_bags_reproduces_the_live_summary_and_plots(recorded_experiment, tmp_path):
    exp = recorded_experiment
    live = exp.summary
    out = tmp_path / "rebuilt"
    assert main([str(exp.bag_dir), "--out", str(out)]) == 0
    rebuilt = json.loads((out / "summary.json").read_text())

    assert set(rebuilt) == set(live)
    assert [r["iteration"] for r in live["iterations"]] == [0, 1]
    for got, want in zip(rebuilt["iterations"], live["iterations"], strict=True):
        assert list(got) == list(want) == [*ITERATION_KEYS, "identified"]
        assert got == want  # same figures, bit for bit (the recorded diagnostics)
    assert live["oracle"] is not None and rebuilt["oracle"] == live["oracle"]
    assert rebuilt["scenario"] == live["scenario"] and rebuilt["mode"] == live["mode"] == "ros"
    assert (out / "table.txt").read_text() == (exp.out_dir / "table.txt").read_text()
    for name in ("convergence.png", "torque.png"):
        img = mpimg.imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300, name
        assert np.ptp(img[..., :3]) > 0.5, f"{name} is blank"

    # every run file carries what the report needs, and its own run
    for i, path in enumerate(run_files(exp.bag_dir)[:2]):
        with BagReader(path) as bag:
            meta = bag.metadata_record()
        assert json.loads(meta[SCENARIO_PARAMS_KEY]) == live["scenario"]
        assert float(meta[ORACLE_DURATION_KEY]) == live["oracle"]["duration_s"]
        run = read_run(path)
        assert run.iteration == i and run.correction is not None
        assert run.correction.iteration == i
        assert run.run.t.size > 500  # ~1.1 s of 1 kHz joint states
        # the planned duration, to the nanosecond of time_from_start
        assert run.reference.duration == pytest.approx(live["iterations"][i]["duration_s"],
                                                       abs=1e-9)


def test_recording_metadata_round_trips_and_report_needs_run_files(tmp_path, capsys):
    params = {"robot.description": "planar2", "path.waypoints": np.array([0.5, -0.25]),
              "sim.seed": np.int64(7)}
    meta = recording_metadata(params, OracleRecord(1.1309641298157622, 0.9601332063432466))
    assert json.loads(meta[SCENARIO_PARAMS_KEY]) == {"path.waypoints": [0.5, -0.25],
                                                     "robot.description": "planar2",
                                                     "sim.seed": 7}
    assert float(meta[ORACLE_DURATION_KEY]) == 1.1309641298157622
    assert ORACLE_DURATION_KEY not in recording_metadata({}, None)
    assert main([str(tmp_path)]) == 1
    assert "no run_*.mcap files in" in capsys.readouterr().err
