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
    first_and_last_runs,
    main,
    read_run,
    recording_metadata,
    run_files,
)
from ilc_experiment.summary import ITERATION_KEYS, OracleRecord
from ilc_recording.bag_io import BagReader, BagWriter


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
    # report.html with the rendered motion, from the live runner (ROS mode) and from the bags
    for d in (exp.out_dir, out):
        page = (d / "report.html").read_text()
        assert "id='iterations'" in page and "oracle" in page, d
        assert "data:image/webp;base64," in page and "id='filmstrip'" in page, d
        assert (d / "motion.webp").is_file() and (d / "filmstrip.png").is_file(), d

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
    assert main([str(tmp_path)]) == 2
    assert "no run_*.mcap files in" in capsys.readouterr().err


def test_first_and_last_runs_fall_back_to_usable_recordings(recorded_experiment, tmp_path,
                                                            capsys):
    """The report compares the first and the last run it can read: an unusable last file
    (here: no joint states in the run's window) gives way to the one before it."""
    src = recorded_experiment.bag_dir
    assert [r.iteration for r in first_and_last_runs(src, [0, 1])] == [0, 1]
    bags = tmp_path / "bags"
    bags.mkdir()
    (bags / "run_000.mcap").write_bytes((src / "run_000.mcap").read_bytes())
    with BagReader(src / "run_001.mcap") as bag, \
            BagWriter(bags / "run_001.mcap", metadata=bag.metadata_record()) as out:
        for m in bag.raw_messages():
            out.add_topic(m.topic, m.type_name)  # once per topic
            if m.topic != "/joint_states":
                out.write(m.topic, m.data, m.log_time_ns)
    runs = first_and_last_runs(bags, [0, 1, 2])
    assert [r.iteration for r in runs] == [0]
    assert "no torque trace for iteration 1: no joint_states" in capsys.readouterr().err
    (bags / "run_000.mcap").write_bytes(b"not an MCAP file")
    assert first_and_last_runs(bags, [0, 1]) == []
    assert "no torque trace for iteration 0: " in capsys.readouterr().err
