"""The main job: ``ilc-experiment --mode ros`` with the three nodes as separate OS processes.

* The default scenario (UR5e with payload) for 2 iterations: exit code 0, summary.json (keys,
  figures equal to the offline mode's), table and plots, one complete MCAP file per run, node
  logs, and no process left behind.
* A node killed mid-run with ``--no-respawn``: the runner names it, exits non-zero and stops the
  other nodes (respawning is covered by ``tests/test_chaos.py``).
* Ctrl-C (SIGINT) to the runner: everything stops cleanly and summary.json is still written;
  meanwhile, on two CPUs or more, the simulator runs alone on the first CPU and the learner and
  planner on the others while a run goes (on every CPU between runs), the runner on the others;
  on one CPU the learner runs at the lower CPU priority ``--learner-nice`` gives it.

The runner is started as ``python -m ilc_experiment.experiment`` with a private domain id and
discovery on localhost; node pids come from its ``started <node> (pid N)`` lines.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from ilc_experiment.bag_report import read_run
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import load_scenario
from ilc_experiment.summary import ITERATION_KEYS
from ilc_recording.bag_io import BagReader
from ilc_ros_common.speedups.cpu_placement import thread_ids
from ilc_ros_common.speedups.shm_segments import (
    mapped_segments,
    participant_segments,
    remove_dead_segments,
)

RUN_DOMAIN_ID = 90
KILL_DOMAIN_ID = 91
SIGINT_DOMAIN_ID = 92
RUNNER_KILL_DOMAIN_ID = 68
NODES = ("robot_sim", "ilc_learner", "topt_planner")
STARTED = re.compile(r"started (\w+) \(pid (\d+)\)")
SUMMARY_KEYS = {"iterations", "oracle", "scenario", "mode", "converged", "stop_reason",
                "stop_kind", "retries", "respawns", "refusals", "faults", "gains"}
FIGURES = ("duration_s", "rms_tracking_error_rad", "max_tracking_error_rad", "max_torque_ratio",
           "saturated_fraction", "dtau_norm", "alpha_norm")


def pid_alive(pid: int) -> bool:
    """True if ``pid`` exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"


class Runner:
    """``ilc-experiment`` as a subprocess in its own session; stdout/stderr collected live."""

    def __init__(self, out: Path, domain_id: int, *args: str) -> None:
        env = dict(os.environ)
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_id),
                   ROS_LOG_DIR=str(out / "ros_log"), MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
        self.argv = [sys.executable, "-m", "ilc_experiment.experiment", "--mode", "ros", "--out",
                     str(out), "--domain-id", str(domain_id), *args]
        self.out = out
        self.proc = subprocess.Popen(self.argv, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self._readers = [threading.Thread(target=self._read, args=(s, d), daemon=True)
                         for s, d in ((self.proc.stdout, self.stdout),
                                      (self.proc.stderr, self.stderr))]
        for r in self._readers:
            r.start()

    @staticmethod
    def _read(stream, dest: list[str]) -> None:
        for line in stream:
            dest.append(line.rstrip("\n"))

    def text(self) -> str:
        return "\n".join(self.stdout)

    def pids(self) -> dict[str, int]:
        return {m.group(1): int(m.group(2)) for line in list(self.stdout)
                if (m := STARTED.search(line))}

    def wait_line(self, pattern: str, timeout_s: float) -> str:
        rx = re.compile(pattern)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            hit = next((ln for ln in list(self.stdout) if rx.search(ln)), None)
            if hit:
                return hit
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        pytest.fail(f"no line matching {pattern!r} (exit code {self.proc.poll()}):\n"
                    f"{self.text()}\n{self.stderr_text()[-3000:]}")

    def wait(self, timeout_s: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f"runner still running after {timeout_s:.0f} s:\n{self.text()}")
        for r in self._readers:
            r.join(timeout=5)
        return code

    def stderr_text(self) -> str:
        return "\n".join(self.stderr)

    def cleanup(self) -> list[str]:
        """Kill whatever is left (runner session, node pids); returns what had to be killed."""
        left = []
        if self.proc.poll() is None:
            left.append(f"runner {self.proc.pid}")
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)
        for name, pid in self.pids().items():
            if pid_alive(pid):
                left.append(f"{name} {pid}")
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        return left


@pytest.fixture
def runner():
    """Factory ``runner(out, domain_id, *args)``; kills anything left over (and then fails)."""
    made: list[Runner] = []

    def factory(out: Path, domain_id: int, *args: str) -> Runner:
        r = Runner(out, domain_id, *args)
        made.append(r)
        return r

    yield factory
    leftovers = [x for r in made for x in r.cleanup()]
    assert not leftovers, f"processes left running: {leftovers}"


def alive_nodes(r: Runner, grace_s: float = 5.0) -> dict[str, int]:
    """Node processes of ``r`` still running ``grace_s`` after the runner exited."""
    pids = r.pids()
    assert set(pids) == set(NODES), f"node pids not all reported: {pids}"
    end = time.monotonic() + grace_s
    while time.monotonic() < end and any(pid_alive(p) for p in pids.values()):
        time.sleep(0.05)
    return {n: p for n, p in pids.items() if pid_alive(p)}


def assert_all_stopped(r: Runner) -> None:
    alive = alive_nodes(r)
    assert not alive, f"orphan node processes: {alive}"


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """``ilc-experiment`` on the default scenario for 2 iterations: (runner, exit code, out dir,
    orphans found); run once for the tests below, everything left over is killed."""
    out = tmp_path_factory.mktemp("ros_default") / "run"
    r = Runner(out, RUN_DOMAIN_ID, "--iterations", "2")
    try:
        code = r.wait(180.0)
        orphans = alive_nodes(r)
    finally:
        r.cleanup()
    return r, code, out, orphans


def test_ros_experiment_on_the_default_scenario(default_run):
    r, code, out, orphans = default_run
    assert code == 0, f"exit code {code}\n{r.text()}\n{r.stderr_text()[-3000:]}"
    assert not orphans, f"orphan node processes: {orphans}"
    assert "Traceback" not in r.stderr_text()

    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == SUMMARY_KEYS
    assert summary["mode"] == "ros"
    assert summary["stop_reason"] == "iteration limit (2) reached"
    assert summary["stop_kind"] == "iteration_limit"
    assert summary["scenario"]["scenario.name"] == "ur5e_payload"
    its = summary["iterations"]
    assert [it["iteration"] for it in its] == [0, 1]
    for it in its:
        assert set(it) == {*ITERATION_KEYS, "identified"}
        assert all(math.isfinite(it[k]) for k in ITERATION_KEYS), it
        # the default scenario is hybrid: the identified payload is reported per iteration
        assert it["identified"]["payload_mass_kg"] == pytest.approx(5.0, rel=0.1), it
    assert math.isfinite(summary["oracle"]["duration_s"]) and summary["oracle"]["duration_s"] > 0
    # Progress line per iteration.
    assert len([ln for ln in r.stdout if re.match(r"iter +\d+ +T=", ln)]) == 2

    # The nodes run the offline mode's sequence (same scenario and seeds). With physical runs
    # (the default scenario's) the plant's state at a run's start depends on when the reference
    # reached the simulator, so the figures agree closely, not bit for bit (the teleported
    # comparisons, tests/test_ros_inprocess.py, are exact).
    offline = run_offline(load_scenario(None), 2, with_oracle=False).summary.iterations
    for it, o in zip(its, offline):
        for f in FIGURES:
            rel = 1e-3 if f == "duration_s" else 0.1
            assert it[f] == pytest.approx(getattr(o, f), rel=rel, abs=1e-6), \
                (it["iteration"], f, it[f], getattr(o, f))
        assert it["identified"].keys() == o.identified.keys()
        k = "payload_mass_kg"  # the well-identified figure (friction terms vary more)
        assert it["identified"][k] == pytest.approx(o.identified[k], rel=0.02), \
            (k, it["identified"][k], o.identified[k])

    for name in ("convergence.png", "torque.png"):
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000, name
    assert (out / "table.txt").read_text().count("\n") >= 4
    for name in NODES:
        assert (out / "logs" / f"{name}.log").stat().st_size > 0, name


def _stamp(t) -> float:
    return t.sec + t.nanosec * 1e-9


def test_ros_experiment_records_every_run(default_run):
    """One MCAP file per run with the reference that ran and the correction learned from it;
    no joint state of any run is lost (looked up across all files): the recorded stamps are
    exactly those the simulator published, which the offline mode reproduces (the default
    scenario publishes at 500 Hz with 1 % drops and stamp jitter, ``robot_sim.sensing``)."""
    r, code, out, _ = default_run
    assert code == 0, r.text()
    its = json.loads((out / "summary.json").read_text())["iterations"]
    assert its
    offline = run_offline(load_scenario(None), len(its), with_oracle=False).runs
    stamps = []
    for path in sorted((out / "bags").glob("*.mcap")):
        with BagReader(path) as bag:
            stamps += [_stamp(m.message.header.stamp) for m in bag.messages(["/joint_states"])]
    stamps = np.unique(stamps)
    # The runner stops at the iteration limit with no extra run: one file per iteration, no more
    # (the planner plans experiment.iterations references and stops).
    names = sorted(p.name for p in (out / "bags").iterdir())
    runs = [n for n in names if n.startswith("run_")]
    assert runs == [f"run_{i:03d}.mcap" for i in range(len(its))], names
    # Anything else is the pending file of late reports (docs/recordings.md), never a run.
    for name in set(names) - set(runs):
        assert name.startswith("pending_"), names
        with BagReader(out / "bags" / name) as bag:
            counts = {t: i.message_count for t, i in bag.topics.items()}
        assert counts.get("/joint_trajectory_controller/joint_trajectory", 0) == 0, counts
        assert counts.get("/joint_states", 0) == 0, counts
    sim_log = (out / "logs" / "robot_sim.log").read_text()
    assert f"(iteration {len(its) - 1}) done" in sim_log, sim_log
    assert f"(iteration {len(its)})" not in sim_log, sim_log  # no run past the limit
    for it in its:
        name = f"run_{it['iteration']:03d}.mcap"
        rec = read_run(out / "bags" / name)
        assert rec.iteration == it["iteration"]
        assert math.isclose(rec.reference.duration, it["duration_s"], rel_tol=1e-6)
        assert rec.correction is not None and rec.correction.iteration == it["iteration"]
        published = offline[it["iteration"]].measured.t  # s since the run start
        # the run's window: physical runs also publish the lead-in before the start. Their
        # start state, hence the phase of the 500 Hz samples, depends on when the reference
        # reached the simulator: the same sampling, to one period.
        published = published[(published >= -1e-6) & (published <= rec.reference.duration + 1e-6)]
        period = float(np.median(np.diff(published)))
        assert rec.run.t.size > 100 and abs(rec.run.t[0] - published[0]) <= period + 1e-8
        assert np.diff(rec.run.t).max() <= np.diff(published).max() + period + 1e-8, \
            f"gap in the joint states of {name}"
        s0 = rec.start_s
        inside = stamps[(stamps >= s0 - 1e-6) & (stamps <= s0 + rec.reference.duration + 1e-6)]
        assert abs(inside.size - published.size) <= 0.02 * published.size + 2, \
            f"joint states of run {it['iteration']} lost"


def test_each_run_file_holds_its_whole_run(default_run):
    """Each run's own file reaches the reference end (the recorder lags the learner on the
    joint states, so their tail arrives after the correction)."""
    r, code, out, _ = default_run
    assert code == 0, r.text()
    for it in json.loads((out / "summary.json").read_text())["iterations"]:
        rec = read_run(out / "bags" / f"run_{it['iteration']:03d}.mcap")
        t = rec.run.t  # joint states at 500 Hz (2 ms), with jitter and 1 % drops
        assert t[-1] > rec.reference.duration - 2e-3 - 0.4 * 2e-3, (it["iteration"], t[-1])


@pytest.fixture
def shm_cleanup():
    """Remove the shared memory the test's killed processes leave behind."""
    before = participant_segments()
    yield
    remove_dead_segments(names=participant_segments() - before, min_age_s=0.0)


def test_runner_reports_a_killed_node_and_stops_the_others(shm_cleanup, runner, tmp_path):
    out = tmp_path / "kill"
    r = runner(out, KILL_DOMAIN_ID, "--scenario", "planar2_payload", "--iterations", "50",
               "--no-oracle", "--no-respawn")
    r.wait_line(r"^iter +0 ", 90.0)
    pids = r.pids()
    mapped = mapped_segments(pids["ilc_learner"])  # its own and those of the nodes it reads
    assert mapped
    os.kill(pids["ilc_learner"], signal.SIGKILL)
    code = r.wait(60.0)
    assert code == 1, f"exit code {code} (1 = a node died)"
    assert "node ilc_learner died (exit code -9)" in r.text()
    assert_all_stopped(r)
    # none is left: the runner removes what its stopped and killed nodes left behind
    assert not mapped & participant_segments(), mapped
    assert re.search(r"removed \d+ shared-memory segment\(s\) of killed processes", r.text())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "node ilc_learner died (exit code -9)"
    assert summary["stop_kind"] == "node_died"
    assert summary["iterations"] and summary["iterations"][0]["iteration"] == 0


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs util-linux's setpriv")
def test_a_runner_killed_outright_takes_its_nodes_with_it(shm_cleanup, runner, tmp_path):
    """SIGKILL leaves the runner no clean stop; its nodes (each in a session of its own) get
    SIGTERM as it dies and stop within the grace instead of running on, on its domain."""
    r = runner(tmp_path / "runner_kill", RUNNER_KILL_DOMAIN_ID, "--scenario", "planar2_payload",
               "--iterations", "50", "--no-oracle", "--no-respawn")
    r.wait_line(r"^iter +0 ", 90.0)
    assert set(r.pids()) == set(NODES) and all(pid_alive(p) for p in r.pids().values())
    os.kill(r.proc.pid, signal.SIGKILL)
    assert r.wait(30.0) == -signal.SIGKILL
    assert_all_stopped(r)


def test_sigint_stops_everything_cleanly_and_writes_the_summary(runner, tmp_path):
    out = tmp_path / "sigint"
    r = runner(out, SIGINT_DOMAIN_ID, "--scenario", "planar2_payload", "--iterations", "50",
               "--no-oracle")
    r.wait_line(r"^iter +0 ", 90.0)
    pids, base = r.pids(), os.getpriority(os.PRIO_PROCESS, r.proc.pid)
    # What the nodes load at start-up, after a whole iteration: no GL library in the simulator
    # (MUJOCO_GL=disable), no scipy in the simulator and the planner (robot_path.cubic_spline).
    maps = {n: Path(f"/proc/{pids[n]}/maps").read_text() for n in NODES}
    assert importlib.util.find_spec("glfw") is not None  # installed (with mujoco), not loaded
    assert "glfw" not in maps["robot_sim"]
    assert [n for n in NODES if "/scipy/" in maps[n]] == ["ilc_learner"]
    cpus = sorted(os.sched_getaffinity(0))  # the runner inherits this process's CPUs
    if len(cpus) >= 2:
        # placed from the first reference on: the simulator alone on the first CPU while a run
        # goes; the learner and the planner on the others; the runner on the others while a run
        # goes and on the first CPU between runs; the learner at the others' priority
        # (--learner-nice default)
        assert {n: os.getpriority(os.PRIO_PROCESS, pids[n]) for n in NODES} == \
            {n: base for n in NODES}
        seen = {n: set() for n in (*NODES, "runner")}
        end = time.monotonic() + 10.0
        # until the runner was seen in both placements (it restores its threads' CPUs at the
        # end, so sampling after the run would see every CPU)
        while time.monotonic() < end and len(seen["runner"]) < 2:
            for n, pid in {**{n: pids[n] for n in NODES}, "runner": r.proc.pid}.items():
                masks = {frozenset(os.sched_getaffinity(t)) for t in thread_ids(pid)}
                if len(masks) == 1:  # not caught while being placed
                    seen[n] |= masks
            time.sleep(0.01)
        first, rest = frozenset(cpus[:1]), frozenset(cpus[1:])
        assert seen == {"robot_sim": {first}, "ilc_learner": {rest}, "topt_planner": {rest},
                        "runner": {rest, first}}, seen
    else:  # the learner 10 steps of CPU priority below the others (--learner-nice default)
        assert {n: os.getpriority(os.PRIO_PROCESS, pids[n]) for n in NODES} == \
            {"robot_sim": base, "ilc_learner": min(base + 10, 19), "topt_planner": base}
    r.proc.send_signal(signal.SIGINT)
    code = r.wait(60.0)
    assert code == 130, f"exit code {code} (130 = interrupted, as a shell reports Ctrl-C)"
    assert "Traceback" not in r.stderr_text(), r.stderr_text()[-3000:]
    assert_all_stopped(r)
    assert "node exit codes" not in r.text(), r.text()  # every node exited on SIGINT, cleanly
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == f"interrupted by signal {int(signal.SIGINT)}"
    assert summary["stop_kind"] == "interrupted"
    assert len(summary["iterations"]) >= 1
    for name in NODES:
        log = (out / "logs" / f"{name}.log").read_text()
        assert "Traceback" not in log and "[fatal]" not in log, (name, log[-2000:])
