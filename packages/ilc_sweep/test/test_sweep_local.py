"""ilc-sweep on the local Ray instance it starts itself: a failing case is recorded with its
error and does not stop the others, a rerun skips the cases done, the same spec gives the same
table; the spec's random paths stay within the limits; bad specs are refused in one line."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from ilc_experiment.scenario import load_scenario
from ilc_sweep.spec import SpecError, expand, parse_spec
from robot_path.path import JointPath

SWEEP = Path(sys.executable).with_name("ilc-sweep")
SPEC = """\
sweep:
  name: local_test
  seed: 5
  scenarios: [planar2_payload]
  iterations: 2
  paths:
    - scenario
    - random: {count: 1, waypoints: 3, spread: 0.5}
  modes: [hybrid, transfer]
  transfer: {learn_paths: 1, learn_iterations: 2, model_margin: 1.0}
  variants:
    - {name: base, params: {}}
    - {name: broken, params: {planner.grid_intervals: 0}}
"""


def sweep(spec: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(SWEEP), str(spec), "--out", str(out), "--cpus", "2",
                           "--progress-s", "1"], capture_output=True, text=True, timeout=600)


def test_failures_recorded_rerun_skips_same_table(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "a"
    r = sweep(spec, out)
    assert r.returncode == 1, r.stdout + r.stderr  # some cases failed, the sweep finished
    rows = pq.read_table(out / "results.parquet").to_pylist()
    cases = expand(parse_spec(__import__("yaml").safe_load(SPEC)))
    assert len({r["case_id"] for r in rows}) == len(cases) == 8
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["variant"] for r in failed} == {"broken"} and len(failed) == 4
    assert all("grid_intervals" in r["error"] for r in failed), failed[0]["error"]
    ok = [r for r in rows if r["status"] == "ok"]
    assert {r["mode"] for r in ok} == {"hybrid", "transfer"}
    assert all(r["iteration"] in (0, 1) for r in ok)
    transfer0 = [r for r in ok if r["mode"] == "transfer" and r["iteration"] == 0]
    hybrid0 = [r for r in ok if r["mode"] == "hybrid" and r["iteration"] == 0]
    # from the learned model iteration 0 is within the limits; from the nominal one it is not
    assert all(r["saturated_fraction"] == 0.0 for r in transfer0)
    assert all(r["saturated_fraction"] > 0.0 for r in hybrid0)
    html = (out / "sweep.html").read_text()
    assert "grid_intervals" in html and html.count("data:image/png;base64,") == 3
    assert "versions" in rows[0] and '"ray"' in rows[0]["versions"]

    placements = pq.read_table(out / "placement.parquet").num_rows
    again = sweep(spec, out)
    assert "8 done already, 0 to run" in again.stdout, again.stdout
    assert pq.read_table(out / "placement.parquet").num_rows == placements  # nothing rerun

    other = tmp_path / "b"
    sweep(spec, other)
    assert comparable(other / "results.parquet") == comparable(out / "results.parquet")


def comparable(table: Path) -> list[dict]:
    """The table's rows with NaN as a string (NaN != NaN)."""
    return [{k: "nan" if isinstance(v, float) and math.isnan(v) else v for k, v in r.items()}
            for r in pq.read_table(table).to_pylist()]


def test_random_paths_within_limits_and_seeded() -> None:
    def paths(seed: int) -> list[np.ndarray]:
        spec = parse_spec({"sweep": {"seed": seed, "scenarios": ["panda_urdf"],
                                     "paths": [{"random": {"count": 6, "spread": 1.6}}],
                                     "modes": ["alpha"]}})
        return [np.asarray(c.waypoints) for c in expand(spec)]

    sc = load_scenario("panda_urdf")
    lim = sc.robot.limits
    center = sc.path.waypoints.mean(axis=0)
    a = paths(1)
    assert len(a) == 6
    for wp in a:
        assert wp.shape == (4, sc.robot.dof)
        assert (wp > lim.lower).all() and (wp < lim.upper).all()
        q = JointPath(wp).q(np.linspace(0.0, 1.0, 4001))  # between the waypoints too
        assert (q >= lim.lower).all() and (q <= lim.upper).all()
        assert (np.abs(wp - center) <= 1.6 + 1e-12).all()
    assert all(np.array_equal(x, y) for x, y in zip(a, paths(1)))
    assert not np.array_equal(a[0], paths(2)[0])


@pytest.mark.parametrize(("text", "needle"), [
    ("sweep: {scenarios: []}", "sweep.scenarios"),
    ("sweep: {scenarios: [planar2_payload], modes: [fast]}", "sweep.modes"),
    ("sweep: {scenarios: [planar2_payload], iterations: 0}", "sweep.iterations"),
    ("sweep: {scenarios: [planar2_payload], pathz: []}", "unknown key(s) sweep.pathz"),
    ("sweep: {scenarios: [planar2_payload], paths: [{waypoints: [[0.1]]}]}",
     "sweep.paths[0].waypoints"),
])
def test_bad_spec_one_line_exit_2(tmp_path: Path, text: str, needle: str) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    r = subprocess.run([str(SWEEP), str(spec), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ilc-sweep: ") and needle in lines[0], lines
    with pytest.raises(SpecError):
        expand(parse_spec(__import__("yaml").safe_load(text)))


def test_transfer_from_model_files(tmp_path: Path) -> None:
    from ilc_experiment.learning_loop import run_offline
    from ilc_experiment.robot_model_file import model_after, save

    sc = load_scenario("planar2_payload")
    (tmp_path / "learned").mkdir()
    save(model_after(sc, run_offline(sc, 2, with_oracle=False)), tmp_path / "learned",
         sc.robot)
    spec = tmp_path / "spec.yaml"
    spec.write_text("""\
sweep:
  scenarios: [planar2_payload, ur5e_payload]
  iterations: 1
  paths: [{random: {count: 1, waypoints: 3, spread: 0.5}}]
  modes: [transfer]
  transfer: {model_from: [learned], model_margin: 1.0}
""")
    out = tmp_path / "out"
    r = sweep(spec, out)
    assert r.returncode == 1, r.stdout + r.stderr
    rows = {r["scenario"]: r for r in pq.read_table(out / "results.parquet").to_pylist()}
    planar, ur5e = rows["planar2_payload"], rows["ur5e_payload"]
    assert planar["status"] == "ok" and planar["learn_paths"] == 0
    assert planar["saturated_fraction"] == 0.0 and planar["max_torque_ratio"] <= 1.0
    assert ur5e["status"] == "failed"
    assert "robot model refused: it is a model of robot 'planar2', not 'ur5e'" in ur5e["error"]


def test_unreachable_cluster_one_line_exit_2(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = subprocess.run([str(SWEEP), str(spec), "--out", str(tmp_path / "o"), "--address",
                        f"127.0.0.1:{port}"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"ilc-sweep: cannot start or reach Ray at 127.0.0.1:{port}: nothing answers at "
        f"127.0.0.1:{port} (Connection refused)"]
