"""The simulator's timing loop over real DDS: unpaced it jumps through idle time, paced it keeps
real time; /clock has its own rate; joint states keep one message per sample with its stamp.

* Unpaced (``sim.realtime_factor`` 0): a reference starting 20 s of sim time in the future runs
  within seconds of wall time; the idle ticks up to its start are still published (stamped every
  1/idle_rate s), the run's joint states are one per controller sample (stamps dt apart, the
  first at the start), and /clock comes at ``sim.clock_rate_hz``, not with every sample; with
  ``sim.clock_wall_rate_hz`` at most that many per wall second, the run's last sample included.
* Paced at ``sim.realtime_factor`` 1: the start delay and the run take their real time.
* Idle: the held state at ``sim.idle_rate_hz`` of wall time (one timer wake-up per tick).
* The profile (``ilc/profile``, on in this process): each run's wall-time figures with its report.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ilc_ros_common.conversions import reference_to_msg, seconds_to_time, time_to_seconds
from ilc_ros_common.diagnostics import diagnostic_values
from ilc_ros_common.speedups.profile import PROFILE, PROFILE_TOPIC
from ilc_ros_common.topics import CLOCK_TOPIC
from rclpy.node import Node
from rclpy.parameter import Parameter
from robot_path.params import load_params_file, path_from_params, robot_from_params
from robot_path.reference import JointReference
from robot_sim.sim_node import SimNode
from rosgraph_msgs.msg import Clock

UNPACED_DOMAIN_ID = 93
PACED_DOMAIN_ID = 94
CAPPED_DOMAIN_ID = 78
IDLE_DOMAIN_ID = 77
PARAMS_DOMAIN_ID = 70
SIM_REPORT = "robot_sim: run"
OK = DiagnosticStatus.OK
DT = 1e-3


def quintic_reference(planar2_file, duration: float = 0.4) -> JointReference:
    """Rest-to-rest quintic along the first 20 % of the planar2 path (feed-forward = nominal T)."""
    params = load_params_file(planar2_file)
    robot = robot_from_params(params)
    path = path_from_params(params, robot)
    q0, q1 = path.q(0.0), path.q(0.2)
    t = np.arange(round(duration / DT) + 1) * DT
    s = t / duration
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    q, qd, qdd = q0 + p[:, None] * (q1 - q0), dp[:, None] * (q1 - q0), ddp[:, None] * (q1 - q0)
    return JointReference(robot.joint_names, t, q, qd, qdd,
                          effort=robot.inverse_dynamics(q, qd, qdd))


@pytest.fixture
def profile_on():
    """The profile on in this process (its nodes' Reporters publish it), off afterwards."""
    PROFILE.enabled = True
    yield
    PROFILE.enabled = False
    PROFILE.take()


def profile_recorder(h):
    """Every status published on the profile topic (a probe node on the harness)."""
    figures: list[DiagnosticStatus] = []
    node = h.add(Node("profile_probe", context=h.context))
    node.create_subscription(DiagnosticArray, PROFILE_TOPIC, lambda m: figures.extend(m.status),
                             10)
    return figures


def wait_profile(h, figures: list[DiagnosticStatus]) -> dict[str, str]:
    """The first run's profile figures."""
    h.wait_for(lambda: figures, 5.0, "the run's profile")
    assert figures[0].name == SIM_REPORT
    return diagnostic_values(figures[0])


def clock_recorder(h):
    """A node on the harness that keeps every /clock time (s)."""
    times: list[float] = []
    lock = threading.Lock()
    node = h.add(Node("clock_probe", context=h.context))

    def on_clock(msg: Clock) -> None:
        with lock:
            times.append(time_to_seconds(msg.clock))

    node.create_subscription(Clock, CLOCK_TOPIC, on_clock, 100)
    return times, lock


def test_unpaced_simulator_jumps_to_the_start_and_keeps_every_sample(make_ros, planar2_file,
                                                                     profile_on):
    h = make_ros(UNPACED_DOMAIN_ID, planar2_file)
    probe = h.probe()
    figures = profile_recorder(h)
    clock, clock_lock = clock_recorder(h)
    rate = [Parameter("sim.clock_rate_hz", Parameter.Type.DOUBLE, 50.0),
            Parameter("sim.clock_wall_rate_hz", Parameter.Type.DOUBLE, 0.0)]  # no wall limit
    sim = h.add(SimNode(context=h.context, parameter_overrides=rate))
    h.wait_for(lambda: probe.pub_traj.get_subscription_count() >= 1
               and sim.protocol.sim_time > 0.05, 10.0,
               "the simulator's subscription and a running clock")
    ref = quintic_reference(planar2_file)
    msg = reference_to_msg(ref)
    start = round(sim.protocol.sim_time + 20.0, 3)
    msg.header.stamp = seconds_to_time(start)
    published_at = sim.protocol.sim_time
    t0 = time.monotonic()
    probe.pub_traj.publish(msg)
    done = probe.wait_report(SIM_REPORT, OK, 0, 15.0, h)
    wall = time.monotonic() - t0
    # At wall-clock pace the 20 s of idle sim time alone would take 20 s.
    assert wall < 12.0, f"20 s of idle sim time took {wall:.1f} s of wall time"
    vals = probe.values(done)
    n = int(vals["samples"])
    end = float(vals["end_time_s"])
    assert abs(end - (start + (n - 1) * DT)) < 1e-6
    # the profile: the run's wall-time figures beside its report, same iteration
    profile = wait_profile(h, figures)
    assert profile["iteration"] == vals["iteration"]
    for key in ("wall_step_s", "wall_publish_s", "wall_setup_s", "wall_run_s"):
        assert 0.0 < float(profile[key]) < wall, (key, profile[key])
    assert float(profile["wall_step_s"]) + float(profile["wall_publish_s"]) <= \
        float(profile["wall_run_s"]), profile
    assert not any(key.startswith("wall_") for key in vals), vals  # not in the run report

    # The probe takes one message per executor wake-up, next to the simulator's ticks: on a
    # loaded machine it can trail the simulator's report by seconds.
    h.wait_for(lambda: any(abs(time_to_seconds(js.header.stamp) - end) < 1e-9
                           for js in probe.snapshot(probe.joint_states)), 30.0, "the last sample")
    states = probe.snapshot(probe.joint_states)
    stamps = np.array([time_to_seconds(js.header.stamp) for js in states])
    assert np.all(np.diff(stamps) > 0), "joint-state stamps not strictly increasing"
    idle = stamps[(stamps > published_at + 0.1) & (stamps < start - 1e-9)]
    # The jump still publishes the held state every idle tick (50 Hz default): ~1000 samples.
    assert idle.size > 900, idle.size
    assert np.allclose(np.diff(idle), 0.02, atol=1e-6), "idle ticks are not 1/idle_rate apart"
    run = stamps[(stamps >= start - 1e-9) & (stamps <= end + 1e-9)]
    assert run.size == n and abs(run[0] - start) < 1e-9
    assert np.allclose(np.diff(run), DT, atol=1e-6), "a run sample is missing or doubled"

    with clock_lock:
        ticks = np.array(clock)
    during = ticks[(ticks >= start - 1e-9) & (ticks <= end + 1e-9)]
    # 50 Hz of sim time over the run plus its last sample, not one per sample (n = 601).
    expected = (end - start) * 50.0
    assert expected - 2 <= during.size <= expected + 3, (during.size, expected, n)
    assert abs(during[-1] - end) < 1e-9, "the run's last sample has no /clock"
    assert np.all(np.diff(ticks) >= 0), "/clock went backwards"
    h.assert_alive()


def test_unpaced_clock_is_limited_in_wall_time_and_keeps_the_run_end(make_ros, planar2_file,
                                                                     profile_on):
    h = make_ros(CAPPED_DOMAIN_ID, planar2_file)
    probe = h.probe()
    figures = profile_recorder(h)
    clock, clock_lock = clock_recorder(h)
    wall_rate = 20.0  # /clock per wall second at most; 1000 Hz of sim time asked for
    rates = [Parameter("sim.clock_rate_hz", Parameter.Type.DOUBLE, 1000.0),
             Parameter("sim.clock_wall_rate_hz", Parameter.Type.DOUBLE, wall_rate)]
    sim = h.add(SimNode(context=h.context, parameter_overrides=rates))
    h.wait_for(lambda: probe.pub_traj.get_subscription_count() >= 1
               and sim.protocol.sim_time > 0.05, 10.0,
               "the simulator's subscription and a running clock")
    msg = reference_to_msg(quintic_reference(planar2_file, duration=2.0))
    start = round(sim.protocol.sim_time + 1.0, 3)
    msg.header.stamp = seconds_to_time(start)
    probe.pub_traj.publish(msg)
    end = float(probe.values(probe.wait_report(SIM_REPORT, OK, 0, 15.0, h))["end_time_s"])
    wall_run = float(wait_profile(h, figures)["wall_run_s"])
    def ticks() -> np.ndarray:
        with clock_lock:
            return np.array(clock)

    h.wait_for(lambda: np.any(np.abs(ticks() - end) < 1e-9), 10.0,
               "the /clock of the run's last sample")
    ticks = ticks()
    during = ticks[(ticks >= start - 1e-9) & (ticks <= end + 1e-9)]
    # 2,200 samples at 1 kHz of sim time would be 2,200 /clock messages; the wall limit leaves
    # one per 1/wall_rate s of the run's wall time, plus the last sample's
    assert 1 <= during.size <= wall_run * wall_rate + 2, (during.size, wall_run)
    assert abs(during[-1] - end) < 1e-9, "the run's last sample has no /clock"
    assert np.all(np.diff(ticks) >= 0), "/clock went backwards"
    h.assert_alive()


def test_simulator_at_realtime_factor_one_keeps_real_time(make_ros, planar2_file, profile_on):
    h = make_ros(PACED_DOMAIN_ID, planar2_file)
    probe = h.probe()
    figures = profile_recorder(h)
    paced = [Parameter("sim.realtime_factor", Parameter.Type.DOUBLE, 1.0)]
    sim = h.add(SimNode(context=h.context, parameter_overrides=paced))
    h.wait_for(lambda: probe.pub_traj.get_subscription_count() >= 1
               and sim.protocol.sim_time > 0.05, 10.0,
               "the simulator's subscription and a running clock")
    ref = quintic_reference(planar2_file)
    msg = reference_to_msg(ref)
    delay = 0.5
    msg.header.stamp = seconds_to_time(sim.protocol.sim_time + delay)
    t0 = time.monotonic()
    probe.pub_traj.publish(msg)
    done = probe.wait_report(SIM_REPORT, OK, 0, 15.0, h)
    wall = time.monotonic() - t0
    motion = int(probe.values(done)["samples"]) * DT  # reference + settle time
    vals = wait_profile(h, figures)
    # Real time: the start delay and the motion each take (at least) their duration.
    assert wall >= 0.95 * (delay + motion), (wall, delay, motion)
    assert float(vals["wall_run_s"]) >= 0.95 * motion, vals["wall_run_s"]
    h.assert_alive()


def test_idle_ticks_keep_their_rate_in_wall_time(make_ros, planar2_file):
    # With nothing to run the simulator publishes the held state at sim.idle_rate_hz (50 Hz) of
    # wall time, as a robot's joint_state_broadcaster does, from one timer wake-up per tick.
    h = make_ros(IDLE_DOMAIN_ID, planar2_file)
    probe = h.probe()
    sim = h.add(SimNode(context=h.context))
    h.wait_for(lambda: sim.protocol.clock_started
               and len(probe.snapshot(probe.joint_states)) > 5, 10.0, "the idle joint states")
    n0, t0 = len(probe.snapshot(probe.joint_states)), time.monotonic()
    time.sleep(3.0)
    n1, t1 = len(probe.snapshot(probe.joint_states)), time.monotonic()
    rate = (n1 - n0) / (t1 - t0)
    assert 45.0 <= rate <= 52.0, f"{rate:.1f} idle joint states per wall second, 50 expected"
    states = probe.snapshot(probe.joint_states)[n0:n1]
    stamps = np.array([time_to_seconds(m.header.stamp) for m in states])
    assert np.allclose(np.diff(stamps), 0.02, atol=1e-6), "idle ticks are not 1/idle_rate apart"
    h.assert_alive()


def test_simulator_refuses_tick_settings_that_would_stall_it(make_ros, planar2_file):
    from robot_path.params import ParamsError
    h = make_ros(PARAMS_DOMAIN_ID, planar2_file)
    for name, kind, value, message in (
            ("sim.max_steps_per_tick", Parameter.Type.INTEGER, 0,
             "sim.max_steps_per_tick must be >= 1, got 0"),
            ("sim.idle_rate_hz", Parameter.Type.DOUBLE, 0.0,
             "sim.idle_rate_hz must be > 0, got 0")):
        with pytest.raises(ParamsError, match=message):
            SimNode(context=h.context, parameter_overrides=[Parameter(name, kind, value)])
