"""Multi-host (issue 12 item 6b): simulator, learner, planner and recorder each in its own Linux
network namespace ("host"), joined by veth pairs on a bridge in a fifth, switch namespace.

The test creates everything itself (unique names, addresses 10.213.<k>.0/24 inside the namespaces
only) and removes it afterwards, also on failure; it is skipped, saying why, only where network
namespaces cannot be created. DDS runs over UDP only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: no
shared memory across "hosts"), discovery by ``ROS_STATIC_PEERS`` with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``. The four processes start in a seeded shuffled order;
the planner's start gate (``planner.wait_for_nodes``) holds iteration 0 until the simulator, the
learner and the recorder are matched, so the recorder gets every run from its first attempt
(checked for the runs before the cut). Once run 1 is recorded,
one host's link is cut for 5 s (``ip link set eth0 down``); the loop must go on (reliable
delivery catches up, or the planner's retry repeats the run) until every iteration up to
:data:`ITERATIONS` is recorded as a complete run, each exactly once.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ilc_experiment.scenario import resolve_scenario
from ilc_recording.bag_io import BagReader, complete_runs

DOMAIN_ID = 94
SEED = 41  # planner first, recorder last (where an ungated start loses runs); cut: learner
ITERATIONS = 4
CUT_S = 5.0
HOSTS = ("robot_sim", "ilc_learner", "topt_planner", "run_recorder")


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20,
                          check=check)


class Network:
    """One namespace per host on a bridge in a switch namespace; :meth:`remove` deletes all."""

    def __init__(self, hosts: tuple[str, ...]) -> None:
        tag = f"ilcmh{os.getpid()}"
        self.switch = f"{tag}_sw"
        self.names = {h: f"{tag}_{i}" for i, h in enumerate(hosts)}
        subnet = 10 + os.getpid() % 240
        self.addresses = {h: f"10.213.{subnet}.{i + 1}" for i, h in enumerate(hosts)}
        self.created: list[str] = []

    def create(self) -> None:
        ip("netns", "add", self.switch)
        self.created.append(self.switch)
        ip("-n", self.switch, "link", "set", "lo", "up")
        ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        ip("-n", self.switch, "link", "set", "br0", "up")
        for i, (host, ns) in enumerate(self.names.items()):
            ip("netns", "add", ns)
            self.created.append(ns)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", self.switch, "link", "add", f"p{i}", "type", "veth", "peer", "name",
               "eth0", "netns", ns)
            ip("-n", self.switch, "link", "set", f"p{i}", "master", "br0", "up")
            ip("-n", ns, "addr", "add", f"{self.addresses[host]}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up")

    def link(self, host: str, up: bool) -> None:
        ip("-n", self.names[host], "link", "set", "eth0", "up" if up else "down")

    def remove(self) -> list[str]:
        """Delete every namespace created (their veths and the bridge go with them)."""
        failed = []
        for ns in reversed(self.created):
            if ip("netns", "del", ns, check=False).returncode != 0:
                failed.append(ns)
        self.created = []
        return failed


def namespaces_available() -> str | None:
    """None if network namespaces can be created here, else why not."""
    if shutil.which("ip") is None:
        return "the 'ip' command (iproute2) is not installed"
    probe = f"ilcmh{os.getpid()}_probe"
    r = ip("netns", "add", probe, check=False)
    if r.returncode != 0:
        return f"cannot create a network namespace: {r.stderr.strip()}"
    ip("netns", "del", probe, check=False)
    return None


def commands(scenario: Path, out: Path) -> dict[str, list[str]]:
    ros = ["--ros-args", "--params-file", str(scenario)]
    py = sys.executable
    return {
        # The planner's gate keeps the first reference back until the simulator, the learner
        # and the recorder subscribe to it; the unpaced simulator jumps through the start delay,
        # so it also waits for its two joint_states subscribers (learner, recorder) across hosts.
        "robot_sim": [py, "-m", "robot_sim.sim_node", *ros, "-p", "sim.wait_for_subscribers:=2"],
        "ilc_learner": [py, "-m", "ilc_learner.learner_node", *ros, "-p", "use_sim_time:=true"],
        "topt_planner": [py, "-m", "topt_planner.planner_node", *ros, "-p", "use_sim_time:=true",
                         "-p", "planner.wait_for_nodes:=robot_sim,ilc_learner,run_recorder",
                         "-p", "planner.retry_timeout:=8.0"],
        "run_recorder": [py, "-m", "ilc_recording.recorder", str(out / "bags"),
                         "--scenario", "planar2_payload"],
    }



def stop(procs: dict[str, subprocess.Popen]) -> None:
    for sig, wait_s in ((signal.SIGINT, 10.0), (signal.SIGKILL, 5.0)):
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, sig)
        end = time.monotonic() + wait_s
        while time.monotonic() < end and any(p.poll() is None for p in procs.values()):
            time.sleep(0.05)


def test_nodes_on_separate_hosts_record_every_run_through_a_link_cut(tmp_path):
    why = namespaces_available()
    if why is not None:
        pytest.skip(f"multi-host test needs Linux network namespaces: {why}")
    net = Network(HOSTS)
    rng = random.Random(SEED)
    order = list(HOSTS)
    rng.shuffle(order)
    cut = rng.choice(HOSTS)
    out = tmp_path / "multihost"
    (out / "logs").mkdir(parents=True)
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    try:
        net.create()
        env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   ROS_STATIC_PEERS=";".join(net.addresses.values()),
                   FASTDDS_BUILTIN_TRANSPORTS="UDPv4", ROS_LOG_DIR=str(out / "ros_log"),
                   PYTHONUNBUFFERED="1")
        cmds = commands(resolve_scenario("planar2_payload"), out)
        for host in order:
            logs[host] = open(out / "logs" / f"{host}.log", "w")
            procs[host] = subprocess.Popen(["ip", "netns", "exec", net.names[host], *cmds[host]],
                                           env=env, stdout=logs[host], stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, start_new_session=True)
            time.sleep(rng.uniform(0.0, 1.0))

        def wait_runs(n: int, timeout_s: float) -> dict[int, list[str]]:
            end = time.monotonic() + timeout_s
            while time.monotonic() < end:
                dead = {h: p.returncode for h, p in procs.items() if p.poll() is not None}
                assert not dead, f"processes exited: {dead}\n{tails(out)}"
                runs = complete_runs(out / "bags") if (out / "bags").is_dir() else {}
                if set(range(n)) <= set(runs):
                    return runs
                time.sleep(0.2)
            pytest.fail(f"fewer than {n} complete runs after {timeout_s:.0f} s: "
                        f"{complete_runs(out / 'bags')}\n{tails(out)}")

        wait_runs(2, 120.0)
        net.link(cut, up=False)
        time.sleep(CUT_S)
        net.link(cut, up=True)
        runs = wait_runs(ITERATIONS, 120.0)
    finally:
        stop(procs)
        for f in logs.values():
            f.close()
        failed = net.remove()
    assert not failed, f"namespaces not removed: {failed}"
    assert not [n for n in net.names.values() if n in ip("netns", "list").stdout]
    assert all(p.returncode is not None for p in procs.values())
    runs = complete_runs(out / "bags")  # after stop: the files finished at SIGINT too
    assert set(range(ITERATIONS)) <= set(runs), runs
    assert all(len(files) == 1 for files in runs.values()), runs
    # The runs before the cut are recorded at their first attempt: the recorder was matched
    # before iteration 0 went out (without the gate, run 0 started before the recorder listened
    # and was recorded only when repeated).
    assert runs[0] == ["run_000.mcap"] and runs[1] == ["run_001.mcap"], runs
    with BagReader(out / "bags" / runs[0][0]) as bag:  # the first run recorded from its start
        counts = {t: i.message_count for t, i in bag.topics.items()}
    assert counts["/joint_trajectory_controller/joint_trajectory"] == 1, counts
    assert counts["/joint_states"] > 1000, counts
    print(f"start order {order}, link of {cut} cut for {CUT_S:g} s; complete runs {runs}")


def tails(out: Path, lines: int = 12) -> str:
    parts = []
    for log in sorted((out / "logs").glob("*.log")):
        text = log.read_text(errors="replace").splitlines()[-lines:]
        parts.append(f"--- {log.name}\n" + "\n".join(text))
    return "\n".join(parts)
