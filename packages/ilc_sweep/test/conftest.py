"""A real two-node Ray cluster for the sweep tests, started with the Ray CLI.

``ray_cluster`` starts a head (``--node-ip-address 127.0.0.1``, custom resource ``head_node``,
1 CPU, no dashboard) and a worker (``127.0.0.2``, another loopback address so that the driver's
``ray.init(_node_ip_address=127.0.0.1)`` attaches to the head; resource ``worker_node``, 1 CPU)
as separate ``ray start --block`` processes, each in its own process group and temp dir, with
``RAY_USAGE_STATS_ENABLED=0``; the head with Ray's single-node setting
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``: its servers listen on 127.0.0.1 only). The head also
serves Ray Client (``client_address``, ``ray://``). Teardown stops both process groups (even
when the test failed); :meth:`RayCluster.kill_worker` kills the worker's group mid-test (a node
lost).

Every Ray process of the test, the sweep command included (:meth:`RayCluster.cmd`), runs in a
network namespace the fixture creates (only a loopback, removed afterwards, also on failure), so
no Ray server can bind or reach beyond it whatever addresses Ray picks.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

RAY = Path(sys.executable).with_name("ray")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ray_env() -> dict[str, str]:
    env = dict(os.environ)
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    # a lost node is declared dead within seconds (health checks every 1 s, 3 misses)
    env["RAY_health_check_period_ms"] = "1000"
    env["RAY_health_check_failure_threshold"] = "3"
    env["RAY_health_check_initial_delay_ms"] = "1000"
    return env


@dataclass
class RayCluster:
    address: str
    client_address: str = ""
    env: dict[str, str] = field(default_factory=ray_env)
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    dirs: list[Path] = field(default_factory=list)
    netns: str = ""

    def cmd(self, args: list[str]) -> list[str]:
        """``args`` run inside the cluster's network namespace."""
        return ["ip", "netns", "exec", self.netns, *args] if self.netns else list(args)

    def kill(self, name: str) -> None:
        p = self.procs.get(name)
        if p is None:
            return
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait(timeout=30)

    def kill_worker(self) -> None:
        self.kill("worker")

    def stop(self) -> None:
        """SIGTERM to each node's process group (``ray start --block`` then stops its
        processes and reaps them), SIGKILL after 15 s."""
        for name in ("worker", "head"):
            p = self.procs.get(name)
            if p is None or p.poll() is not None:
                continue
            try:
                os.killpg(p.pid, signal.SIGTERM)
                p.wait(timeout=15)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
            self.kill(name)
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)


def _start(name: str, args: list[str], temp: Path, log: Path, env: dict[str, str],
           cluster: RayCluster) -> subprocess.Popen:
    return subprocess.Popen(cluster.cmd([str(RAY), "start", "--block", "--temp-dir", str(temp),
                                         *args]),
                            env=env, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _wait_started(log: Path, timeout: float, cluster: RayCluster) -> None:
    """Until ``ray start`` logged that its node runs (a driver connecting before the GCS is up
    can hang)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for name, p in cluster.procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"ray {name} exited with {p.returncode}: "
                                   f"{log.read_text()[-1000:]}")
        if "Ray runtime started" in log.read_text():
            return
        time.sleep(0.5)
    raise RuntimeError(f"ray start did not start within {timeout} s: {log.read_text()[-1000:]}")


def _wait_nodes(address: str, n: int, timeout: float, cluster: RayCluster) -> None:
    probe = ("import ray, sys; ray.init(address=sys.argv[1], _node_ip_address='127.0.0.1', "
             "log_to_driver=False); print(sum(1 for x in ray.nodes() if x['Alive']))")
    end = time.monotonic() + timeout
    last = ""
    while time.monotonic() < end:
        for name, p in cluster.procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"ray {name} exited with {p.returncode}")
        r = subprocess.run(cluster.cmd([sys.executable, "-c", probe, address]),
                           capture_output=True,
                           text=True, env=ray_env(), timeout=60)
        last = r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr[-300:]
        if r.returncode == 0 and last == str(n):
            return
        time.sleep(1.0)
    raise RuntimeError(f"the Ray cluster did not have {n} nodes after {timeout} s: {last}")


def _wait_port(port: int, timeout: float, cluster: RayCluster) -> None:
    """Until something listens on 127.0.0.1:``port`` in the cluster's namespace (the head's Ray
    Client server starts after the node)."""
    probe = ("import socket, sys; s = socket.socket(); "
             "sys.exit(s.connect_ex(('127.0.0.1', int(sys.argv[1]))))")
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if subprocess.run(cluster.cmd([sys.executable, "-c", probe, str(port)]),
                          timeout=30).returncode == 0:
            return
        time.sleep(0.5)
    raise RuntimeError(f"nothing listens on 127.0.0.1:{port} after {timeout} s")


@pytest.fixture
def ray_cluster(tmp_path: Path):
    """A head and a worker node (see the module docstring); stopped afterwards."""
    port = free_port()
    address = f"127.0.0.1:{port}"
    client_port = free_port()
    netns = f"ilcray{os.getpid()}"
    cluster = RayCluster(address, f"ray://127.0.0.1:{client_port}", netns=netns)
    logs = tmp_path / "ray_logs"
    logs.mkdir()
    subprocess.run(["ip", "netns", "add", netns], check=True)
    try:
        subprocess.run(cluster.cmd(["ip", "link", "set", "lo", "up"]), check=True)
        head_tmp = Path(tempfile.mkdtemp(prefix="ilc_rh_"))
        worker_tmp = Path(tempfile.mkdtemp(prefix="ilc_rw_"))
        cluster.dirs += [head_tmp, worker_tmp]
        common = ["--num-cpus", "1", "--num-gpus", "0",
                  "--object-store-memory", str(80 * 1024 * 1024)]
        cluster.procs["head"] = _start("head", [
            "--head", "--node-ip-address", "127.0.0.1", "--port", str(port),
            "--include-dashboard", "false", "--resources", '{"head_node": 1}',
            "--ray-client-server-port", str(client_port),
            "--dashboard-agent-listen-port", str(free_port()),
            "--min-worker-port", "20000", "--max-worker-port", "20999", *common],
            head_tmp, logs / "head.log", {**ray_env(), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"},
            cluster)
        _wait_started(logs / "head.log", 120, cluster)
        _wait_nodes(address, 1, 120, cluster)
        cluster.procs["worker"] = _start("worker", [
            "--address", address, "--node-ip-address", "127.0.0.2",
            "--resources", '{"worker_node": 1}',
            "--dashboard-agent-listen-port", str(free_port()),
            "--min-worker-port", "21000", "--max-worker-port", "21999", *common],
            worker_tmp, logs / "worker.log", ray_env(), cluster)
        _wait_started(logs / "worker.log", 120, cluster)
        _wait_nodes(address, 2, 120, cluster)
        _wait_port(client_port, 60, cluster)
        yield cluster
    finally:
        cluster.stop()
        subprocess.run(["ip", "netns", "del", netns], check=False)
