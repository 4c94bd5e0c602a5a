"""ilc-sweep on a real two-node Ray cluster (head and worker started with the Ray CLI, on
loopback): the cases run on both nodes; a worker killed mid-sweep loses no case and runs none
twice in the table."""

from __future__ import annotations

import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pyarrow.parquet as pq

SWEEP = Path(sys.executable).with_name("ilc-sweep")


def write_spec(path: Path, count: int, iterations: int) -> Path:
    path.write_text(f"""\
sweep:
  name: cluster_test
  seed: 11
  scenarios: [planar2_payload]
  iterations: {iterations}
  paths:
    - scenario
    - random: {{count: {count}, waypoints: 3, spread: 0.6}}
  modes: [alpha, hybrid]
""")
    return path


def in_process(spec: Path) -> list[tuple]:
    """(case id, iteration, T, torque ratio) of every case run here, one after the other."""
    from ilc_sweep.cases import run_case
    from ilc_sweep.spec import expand, load_spec

    return [(r["case_id"], r["iteration"], r["duration_s"], r["max_torque_ratio"])
            for c in expand(load_spec(spec)) for r in run_case(c)]


def check_table(out: Path, expected: list[tuple]) -> set[str]:
    """The table holds exactly the rows of the cases run in one process: none lost, none
    twice, the same figures."""
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows if r["error"]]
    per = Counter((r["case_id"], r["iteration"]) for r in rows)
    assert max(per.values()) == 1, per.most_common(3)  # none twice
    got = [(r["case_id"], r["iteration"], r["duration_s"], r["max_torque_ratio"]) for r in rows]
    assert got == expected
    return {r["case_id"] for r in rows}


def test_cases_run_on_head_and_worker(ray_cluster, tmp_path: Path) -> None:
    spec = write_spec(tmp_path / "spec.yaml", count=3, iterations=2)
    out = tmp_path / "out"
    r = subprocess.run(ray_cluster.cmd([str(SWEEP), str(spec), "--out", str(out), "--address",
                        ray_cluster.address, "--progress-s", "1"]),
                       capture_output=True, text=True, env=ray_cluster.env, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    check_table(out, in_process(spec))
    nodes = Counter(p["node"] for p in pq.read_table(out / "placement.parquet").to_pylist())
    assert nodes["head_node"] >= 1 and nodes["worker_node"] >= 1, nodes
    assert "cases: done" in r.stdout
    html = (out / "sweep.html").read_text()
    assert "finished" in html and "data:image/png;base64," in html


def test_ray_client_address(ray_cluster, tmp_path: Path) -> None:
    spec = write_spec(tmp_path / "spec.yaml", count=1, iterations=2)
    out = tmp_path / "out"
    r = subprocess.run(ray_cluster.cmd([str(SWEEP), str(spec), "--out", str(out), "--address",
                        ray_cluster.client_address]), capture_output=True, text=True,
                       env=ray_cluster.env, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    check_table(out, in_process(spec))


def test_worker_killed_mid_sweep(ray_cluster, tmp_path: Path) -> None:
    spec = write_spec(tmp_path / "spec.yaml", count=6, iterations=3)
    out = tmp_path / "out"
    log = (tmp_path / "sweep.log").open("w")
    proc = subprocess.Popen(ray_cluster.cmd([str(SWEEP), str(spec), "--out", str(out), "--address",
                             ray_cluster.address, "--progress-s", "1"]),
                            stdout=log, stderr=subprocess.STDOUT, env=ray_cluster.env)
    try:
        placement = out / "placement.parquet"
        end = time.monotonic() + 300
        on_worker = 0
        while time.monotonic() < end and proc.poll() is None:
            if placement.is_file():
                try:
                    recs = pq.read_table(placement).to_pylist()
                except OSError:  # being replaced
                    recs = []
                on_worker = sum(1 for p in recs if p["node"] == "worker_node")
                if on_worker >= 1:
                    break
            time.sleep(0.2)
        assert proc.poll() is None, "the sweep ended before the worker could be killed"
        assert on_worker >= 1, "no case ran on the worker"
        ray_cluster.kill_worker()
        rc = proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    text = (tmp_path / "sweep.log").read_text()
    assert rc == 0, text[-3000:]
    cases = check_table(out, in_process(spec))
    recs = pq.read_table(out / "placement.parquet").to_pylist()
    assert Counter(p["case_id"] for p in recs) == Counter({c: 1 for c in cases})
    assert any(p["node"] == "head_node" for p in recs)
