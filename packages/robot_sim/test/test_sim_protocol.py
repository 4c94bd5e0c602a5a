"""The simulator's protocol on its own (robot_sim.sim_protocol): events in, actions out, no DDS.

A real planar2 MuJoCo plant under the protocol, driven by reference events and timer ticks with
a wall time the test chooses: run scheduling at the reference's stamp, idle ticks and the jump
to a start, preemption, rejections, the held reference of a resumed simulator, pacing, /clock in
sim and wall time, the kept sim time, failed and stopped runs, the timer period.
"""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.params import ParamsError
from robot_path.stamps import to_ns
from robot_sim.controller import ControllerGains
from robot_sim.noise import MeasurementNoise
from robot_sim.plant import MujocoPlant
from robot_sim.sensing import Sensing, SensorStream
from robot_sim.sim_actions import Clock, JointStates, Log, Persist, RunReport, SetTimer
from robot_sim.sim_protocol import NODE_PARAMS, RUN_TICK_S, SimConfig, SimProtocol

DT = 1e-3
IDLE = 0.02
GAINS = ControllerGains.uniform(2, kp=400.0, kd=40.0)


@pytest.fixture
def plant(rigid_plant_model):
    xml, model = rigid_plant_model
    return MujocoPlant(xml, model.limits, GAINS, MeasurementNoise(q_std=1e-4))


@pytest.fixture
def reference(rigid_plant_model, quintic, ref_for):
    """A 0.2 s rest-to-rest quintic (201 points) of the planar2 plant."""
    return ref_for(rigid_plant_model[1], *quintic([0.1, -0.2], [0.4, 0.3], 0.2))


def protocol(plant, sim_time: float = 0.0, **config) -> SimProtocol:
    """A protocol at rest at (0.1, -0.2) rad, clock at ``sim_time`` s."""
    settings = dict(idle_dt=IDLE, clock_dt=0.01, clock_wall_dt=0.0, settle_time=0.05, seed=7)
    return SimProtocol(plant, SimConfig(**{**settings, **config}), Sensing(),
                       np.array([0.1, -0.2]), sim_time)


def run_until(p: SimProtocol, wall: float, step: float, done, ticks: int = 20000,
              subscribers: int = 0) -> tuple[list, float]:
    """Tick every ``step`` s of wall time from ``wall`` until ``done(actions)``; all actions and
    the wall time reached."""
    actions: list = []
    for _ in range(ticks):
        actions += p.on_tick(wall, subscribers)
        if done(actions):
            return actions, wall
        wall += step
    raise AssertionError(f"not done after {ticks} ticks: {actions[-5:]}")


def stamps(actions) -> np.ndarray:
    """Stamps (ns) of every joint state in ``actions``, in order."""
    parts = [a.stamps_ns for a in actions if isinstance(a, JointStates)]
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def reports(actions, level: str | None = None) -> list[RunReport]:
    return [a for a in actions if isinstance(a, RunReport) and level in (None, a.level)]


def run_done(actions) -> bool:
    return any(r.end_of_run for r in reports(actions))


def test_idle_ticks_publish_the_held_state_at_the_idle_rate_of_wall_time(plant):
    p = protocol(plant)
    first = p.on_tick(100.0)
    assert [type(a) for a in first] == [Clock, JointStates, SetTimer]  # /clock before the state
    assert first[-1] == SetTimer(IDLE) and p.timer_period_s == IDLE
    held = first[1]
    np.testing.assert_array_equal(held.position, [[0.1, -0.2]])
    np.testing.assert_array_equal(held.velocity, 0.0)
    assert held.stamps_ns.tolist() == [to_ns(IDLE)]
    assert p.on_tick(100.0 + 0.5 * IDLE) == []  # early wake-up: nothing
    out = []
    for k in range(1, 51):  # 1 s of wall time (the timer wakes a little late)
        out += p.on_tick(100.0 + k * (IDLE + 1e-6))
    assert np.diff(stamps(out)).tolist() == [to_ns(IDLE)] * 49
    assert p.sim_time == pytest.approx(51 * IDLE)
    assert not any(isinstance(a, SetTimer) for a in out)  # the period stays


def test_the_clock_waits_for_the_joint_state_subscribers(plant):
    p = protocol(plant, min_subscribers=2)
    assert not p.clock_started
    assert [a for a in p.on_tick(1.0, subscribers=1) if not isinstance(a, SetTimer)] == []
    assert p.sim_time == 0.0
    out = p.on_tick(1.0 + IDLE, subscribers=2)
    assert Log("info", "2 joint_states subscriber(s): clock started") in out
    assert p.clock_started and stamps(out).size == 1


def test_an_unpaced_run_jumps_to_its_start_and_sends_every_sample_once(plant, reference):
    p = protocol(plant)
    p.on_tick(0.0)
    start = p.sim_time + 1.0
    accepted = p.on_reference(reference, start, iteration=3)
    assert SetTimer(RUN_TICK_S) in accepted and p.pending is not None
    # the idle ticks up to the start go out at once (in 2 ms ticks of wall time, not 1 s)
    out, wall = run_until(p, 0.002, 0.002, run_done)
    assert wall < 0.1
    js = stamps(out)
    idle, run = js[js < to_ns(start)], js[js >= to_ns(start)]
    assert np.diff(idle).tolist() == [to_ns(IDLE)] * (idle.size - 1)
    n = round((reference.duration + 0.05) / DT) + 1
    assert run.size == n and run[0] == to_ns(start)
    np.testing.assert_array_equal(run - run[0], to_ns(np.arange(n) * DT))
    (done,) = reports(out)
    assert done.level == "ok" and done.message == "run 0 done" and done.end_of_run
    assert done.values["iteration"] == 3 and done.values["samples"] == n
    assert done.values["start_time_s"] == start
    assert done.values["end_time_s"] == pytest.approx(start + (n - 1) * DT, abs=1e-12)
    assert out.index(done) == len(out) - 3  # after the last sample: then its log, the timer
    assert out[-1] == SetTimer(IDLE) and p.runs == 1 and not p.running
    # the run's samples are the offline run of the same reference and seed, bit for bit
    offline = protocol(plant).plant
    offline.reseed(7 + 3)
    ex = offline.start(reference, 0.05)
    ex.advance()
    measured = SensorStream(Sensing(), DT, ex.n_samples, 2, 10).run(ex)
    q = np.concatenate([a.position for a in out if isinstance(a, JointStates)])[-n:]
    np.testing.assert_array_equal(q, measured.q_m)


def test_a_reference_stamped_zero_starts_now_and_the_held_pose_is_its_end(plant, reference):
    p = protocol(plant)
    p.on_tick(0.0)
    now = p.sim_time
    p.on_reference(reference, 0.0, iteration=0)
    out, _ = run_until(p, 0.002, 0.002, run_done)
    assert stamps(out)[0] == to_ns(now)  # no idle tick before it
    after = p.on_tick(10.0)
    held = next(a for a in after if isinstance(a, JointStates))
    last = next(a for a in reversed(out) if isinstance(a, JointStates))
    np.testing.assert_array_equal(held.position[0], last.position[-1])
    np.testing.assert_array_equal(held.effort[0], last.effort[-1])


def test_rejected_references_are_reported_and_not_run(plant, reference, rigid_plant_model,
                                                      quintic, ref_for):
    p = protocol(plant, max_duration=0.1)
    p.on_tick(0.0)
    p.on_tick(IDLE)
    cases = [(reference, 0.0, "exceeds sim.max_duration 0.1 s"),
             (reference, 0.5 * IDLE, "is in the past")]
    q = np.array([[5.0, 0.0]] * 3)  # beyond the joint limit
    wild = ref_for(rigid_plant_model[1], np.array([0.0, 0.05, 0.1]), q, 0 * q, 0 * q)
    cases.append((wild, 0.0, "position"))
    for ref, stamp, why in cases:
        out = p.on_reference(ref, stamp, iteration=4)
        (rejected,) = reports(out, "error")
        assert rejected.message.startswith("rejected trajectory: ") and why in rejected.message
        assert rejected.values == {"run": 0, "iteration": 4}
        assert not [a for a in out if isinstance(a, Log)]  # the node logs the report
        assert p.pending is None and not p.running
    (bad,) = reports(p.on_bad_reference("3 points but 2 time stamps", 5))
    assert bad.message == "rejected trajectory: 3 points but 2 time stamps"
    assert bad.values["iteration"] == 5 and p.runs == 0


def test_a_new_reference_preempts_the_running_one(plant, reference):
    p = protocol(plant, max_steps=20)
    p.on_tick(0.0)
    p.on_reference(reference, 0.0, iteration=0)
    run_until(p, 0.002, 0.002, lambda _a: p.running and p.execution.k >= 40)
    out = p.on_reference(reference, 0.0, iteration=1)
    (preempted,) = reports(out, "warn")
    assert preempted.message == "run 0 preempted by a new trajectory"
    assert preempted.values == {"run": 0, "iteration": 0} and p.runs == 1
    out, _ = run_until(p, 1.0, 0.002, run_done)
    (done,) = reports(out)
    assert done.message == "run 1 done" and done.values["iteration"] == 1


def test_a_resumed_simulator_ignores_the_held_reference_of_a_run_before_it(plant, reference):
    p = protocol(plant, sim_time=10.0, keeps_state=True)
    out = p.on_reference(reference, 5.0, iteration=2)
    assert out == [Log("warn", "ignoring a reference (iteration 2) that started at 5.000 s, "
                               "before the resumed clock 10.000 s")]
    assert p.pending is None and reports(out) == []
    p.on_reference(reference, 0.0, iteration=3)
    run_until(p, 0.0, 0.002, run_done)
    # once it ran, a reference from the past is an error again
    (late,) = reports(p.on_reference(reference, 5.0, iteration=4), "error")
    assert "is in the past" in late.message
    # without a state file, one from the past is rejected from the start
    fresh = protocol(plant, sim_time=10.0)
    assert "is in the past" in reports(fresh.on_reference(reference, 5.0, 2))[0].message


def test_the_sim_time_is_persisted_at_each_start_and_twice_a_second_while_idle(plant, reference):
    p = protocol(plant, keeps_state=True)
    out = []
    for k in range(50):  # 1 s of idle ticks (the timer wakes a little late)
        out += p.on_tick(k * (IDLE + 1e-6))
    saves = [a.sim_time for a in out if isinstance(a, Persist)]
    assert saves == pytest.approx([IDLE, 26 * IDLE])  # at 0 s and 0.5 s of wall time
    start = p.sim_time + 0.1
    p.on_reference(reference, start, iteration=0)
    out, _ = run_until(p, 1.0, 0.002, run_done)
    saves = [a.sim_time for a in out if isinstance(a, Persist)]
    assert saves[-1] == pytest.approx(start + reference.duration + 0.05)
    assert not any(isinstance(a, Persist) for a in protocol(plant).on_tick(0.0))


def test_paced_runs_and_waits_keep_real_time(plant, reference):
    p = protocol(plant, realtime_factor=1.0)
    p.on_tick(0.0)
    start = p.sim_time + 0.1
    p.on_reference(reference, start, iteration=0)
    _, wall = run_until(p, IDLE, IDLE + 1e-6, lambda _a: p.running)  # idle at wall pace
    assert wall == pytest.approx(0.1, abs=1.5 * IDLE)
    samples = 0
    for k in range(1, 51):  # 0.1 s of wall time in 2 ms ticks: 2 controller steps each
        samples += stamps(p.on_tick(wall + k * 0.002)).size
    assert samples == pytest.approx(100, abs=2)
    assert stamps(p.on_tick(wall + 50 * 0.002)).size == 0  # no wall time, no step
    half = protocol(plant, realtime_factor=0.5)
    half.on_reference(reference, 0.0, 0)
    half.on_tick(0.0)
    assert stamps(half.on_tick(0.1)).size == 50


def test_clock_in_sim_time_and_at_most_once_per_wall_period(plant, reference):
    p = protocol(plant, clock_dt=0.01, clock_wall_dt=0.0)
    p.on_tick(0.0)
    p.on_reference(reference, 0.0, iteration=0)
    out, _ = run_until(p, 0.002, 0.002, run_done)
    ticks = np.array([a.t for a in out if isinstance(a, Clock)])
    js = stamps(out)
    run = ticks[ticks >= js[0] * 1e-9 - 1e-12]
    end = reports(out)[0].values["end_time_s"]
    assert run[-1] == end and np.all(np.diff(ticks) > 0)
    assert np.allclose(np.diff(run[:-1]), 0.01, atol=1.5e-3)  # every 10 ms of sim time
    # each /clock comes right before the joint state of its sample
    for i, a in enumerate(out):
        if isinstance(a, Clock) and a.t >= js[0] * 1e-9:
            nxt = next(b for b in out[i + 1:] if isinstance(b, JointStates))
            assert nxt.stamps_ns[0] == to_ns(a.t)
    # a wall limit of 5 ms with ticks 1 ms apart: one /clock per 5 ticks, plus the last sample
    capped = protocol(plant, clock_dt=0.001, clock_wall_dt=0.005, max_steps=10)
    capped.on_reference(reference, 0.0, iteration=0)
    out, wall = run_until(capped, 0.0, 0.001, run_done)
    ticks = [a.t for a in out if isinstance(a, Clock)]
    assert len(ticks) <= wall / 0.005 + 2 and ticks[-1] == reports(out)[0].values["end_time_s"]


def test_a_failed_run_is_reported_and_the_simulator_goes_on(plant, reference):
    p = protocol(plant)
    p.on_tick(0.0)
    p.on_reference(reference, 0.0, iteration=6)
    run_until(p, 0.002, 0.002, lambda _a: p.running)
    p.plant.mj_data.qpos[1] = np.nan  # what a blown-up integration leaves
    out = p.on_tick(0.004)
    (failed,) = reports(out, "error")
    assert failed.message.startswith("run 0 aborted: simulation diverged")
    assert failed.values == {"run": 0, "iteration": 6} and not failed.end_of_run
    assert p.runs == 1 and not p.running and out[-1] == SetTimer(IDLE)
    assert stamps(p.on_tick(1.0)).size == 1  # idle again
    p.on_reference(reference, 0.0, iteration=7)
    out, _ = run_until(p, 1.002, 0.002, run_done)
    assert reports(out)[0].message == "run 1 done"


def test_the_protective_stop_ends_the_run_with_an_error_report(rigid_plant_model, reference):
    xml, model = rigid_plant_model
    stiff = MujocoPlant(xml, model.limits, GAINS, None, DT, max_following_error=1e-5)
    p = protocol(stiff)
    p.on_reference(reference, 0.0, iteration=0)
    out, _ = run_until(p, 0.0, 0.002, run_done)
    (stop,) = reports(out)
    assert stop.level == "error" and stop.end_of_run and stop.values["aborted"] == 1
    assert "protective stop" in stop.message
    assert stamps(out).size == stop.values["samples"] < 250


def test_settings_come_from_the_parameters_and_bad_ones_are_named():
    defaults = {s.name: s.default for s in NODE_PARAMS}
    c = SimConfig.from_params({**defaults, "sim.state_file": "/tmp/x", "sim.seed": 4})
    assert (c.idle_dt, c.clock_dt, c.clock_wall_dt, c.max_steps) == (0.02, 0.01, 0.005, 200)
    assert c.keeps_state and c.seed == 4 and c.settle_time == 0.2
    assert SimConfig.from_params({"sim.clock_wall_rate_hz": 0.0}).clock_wall_dt == 0.0
    for name, value, message in (("sim.max_steps_per_tick", 0, "must be >= 1, got 0"),
                                 ("sim.idle_rate_hz", 0.0, "must be > 0, got 0"),
                                 ("sim.clock_rate_hz", -1.0, "must be > 0, got -1"),
                                 ("sim.clock_wall_rate_hz", float("nan"), "must be >= 0"),
                                 ("sim.realtime_factor", -2.0, "must be >= 0, got -2")):
        with pytest.raises(ParamsError, match=f"{name} {message}"):
            SimConfig.from_params({**defaults, name: value})
