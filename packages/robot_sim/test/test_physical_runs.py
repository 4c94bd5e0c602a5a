"""The simulator as a robot: physical runs, command interfaces, joint_states as drivers publish.

A real planar2 MuJoCo plant under :class:`robot_sim.sim_protocol.SimProtocol` with physical runs
(``teleport`` false): every reference executed from the plant's current state (the JTC's segment
from the measured state to the first point), the last point held and simulated between motions;
the position interface's servo and the JTC's error for an effort field; gravity compensation by
the drive; alphabetical joint_states with extra joints and effort in the drive's unit.
"""

from __future__ import annotations

import numpy as np
import pytest
from ilc_ros_common.diagnostics_contract import APPROACH_STATUS, SIM_STATUS
from robot_path.approach import REST_VELOCITY
from robot_path.params import ParamsError
from robot_path.stamps import from_ns
from robot_sim.controller import INTEGRAL_SHARE, ControllerGains
from robot_sim.joint_states_layout import JointStatesLayout
from robot_sim.noise import MeasurementNoise
from robot_sim.plant import EFFORT_FIELD_ERROR, POSITION_SERVO_INTEGRAL_HZ, MujocoPlant
from robot_sim.sensing import Sensing
from robot_sim.sim_actions import JointStates, RunReport
from robot_sim.sim_protocol import SimConfig, SimProtocol

GAINS = ControllerGains.uniform(2, kp=400.0, kd=40.0)
Q0, Q1 = np.array([0.1, -0.2]), np.array([0.4, 0.3])


def make_plant(rigid_plant_model, **options) -> MujocoPlant:
    xml, model = rigid_plant_model
    return MujocoPlant(xml, model.limits, GAINS, MeasurementNoise(q_std=1e-5), **options)


def physical(plant, layout=None, **options) -> SimProtocol:
    """Physical runs at rest at Q0, unpaced, 20 ms idle ticks."""
    config = SimConfig(idle_dt=0.02, clock_dt=0.01, clock_wall_dt=0.0, settle_time=0.05, seed=3,
                       teleport=False, **options)
    return SimProtocol(plant, config, Sensing(), Q0, 0.0, layout)


def tick_until(p: SimProtocol, done, wall: float = 0.0, step: float = 0.002,
               ticks: int = 20000) -> tuple[list, float]:
    actions: list = []
    for _ in range(ticks):
        actions += p.on_tick(wall)
        wall += step
        if done(actions):
            return actions, wall
    raise AssertionError(f"not done after {ticks} ticks")


def ends(actions) -> list[RunReport]:
    return [a for a in actions if isinstance(a, RunReport) and a.end_of_run]


def rows(actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stamps s, positions, velocities, efforts of every joint state in ``actions``."""
    js = [a for a in actions if isinstance(a, JointStates)]
    return (from_ns(np.concatenate([a.stamps_ns for a in js])),
            *(np.concatenate([getattr(a, k) for a in js]) for k in
              ("position", "velocity", "effort")))


def motion(model, q_from, q_to, duration, quintic, ref_for, effort=True):
    ref = ref_for(model, *quintic(q_from, q_to, duration))
    return ref if effort else type(ref)(ref.joint_names, ref.t, ref.positions, ref.velocities,
                                        ref.accelerations)


def test_a_run_starts_from_the_held_state_and_the_plant_never_jumps(rigid_plant_model, quintic,
                                                                    ref_for):
    model = rigid_plant_model[1]
    p = physical(make_plant(rigid_plant_model))
    out = p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for), 0.1, 0)
    first, wall = tick_until(p, ends)
    held = p.plant.mj_data.qpos.copy()
    # idle: the controller holds the last point, the plant is simulated; states at rest
    idle, wall = tick_until(p, lambda a: len([x for x in a if isinstance(x, JointStates)]) >= 10,
                            wall, step=0.02)
    t_idle, q_idle, qd_idle, _ = rows(idle)
    assert (np.diff(t_idle) > 0).all() and t_idle[0] > rows(first)[0][-1]
    assert (np.abs(qd_idle) <= REST_VELOCITY).all()
    assert np.abs(q_idle - Q1).max() < 5e-3  # the last point, held
    # a second reference from the other pose, its first point 0.1 rad away from where the arm
    # rests: no reset; the JTC's segment brings it there by the start stamp
    away = Q1 + np.array([0.1, -0.1])
    start = p.sim_time + 0.5
    out = p.on_reference(motion(model, away, Q0, 1.0, quintic, ref_for), start, 1)
    assert not any(isinstance(a, RunReport) for a in out)
    second, _ = tick_until(p, ends, wall)
    t, q, _, _ = rows(second)
    assert t[0] < start  # from the next update on, before its stamp
    np.testing.assert_allclose(q[0], q_idle[-1], atol=2e-3)  # where the hold left it
    assert np.abs(np.diff(q, axis=0)).max() < 5e-3  # never a jump (1 ms samples)
    at_start = int(np.argmin(np.abs(t - start)))
    assert np.abs(q[at_start] - away).max() < 0.02  # brought to the first point by its stamp
    assert np.abs(held - Q1).max() < 5e-3
    (report,) = ends(second)
    assert report.level == "ok" and report.name == SIM_STATUS
    assert report.values["samples"] == round((1.0 + 0.05) / 1e-3) + 1  # the run from its stamp


def test_a_reference_stamped_zero_starts_at_the_next_update(rigid_plant_model, quintic,
                                                            ref_for):
    model = rigid_plant_model[1]
    p = physical(make_plant(rigid_plant_model))
    p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for), 0.0, 0)
    first, wall = tick_until(p, ends)
    last = rows(first)[0][-1]
    out = p.on_reference(motion(model, Q1, Q0, 1.0, quintic, ref_for), 0.0, 1)
    assert not [a for a in out if isinstance(a, RunReport)]
    second, _ = tick_until(p, ends, wall)
    t = rows(second)[0]
    assert t[0] == pytest.approx(last + 1e-3, abs=1e-9)  # the next controller sample
    assert ends(second)[0].values["start_time_s"] == pytest.approx(t[0], abs=1e-9)
    # a stamp further ahead than sim.max_duration is refused (it would be followed from now on)
    out = p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for), p.sim_time + 1e4, 2)
    (rejected,) = [a for a in out if isinstance(a, RunReport)]
    assert rejected.level == "error" and "sim.max_duration" in rejected.message


def test_an_approach_move_is_reported_as_one(rigid_plant_model, quintic, ref_for):
    p = physical(make_plant(rigid_plant_model))
    p.on_approach(motion(rigid_plant_model[1], Q0, Q1, 1.0, quintic, ref_for), 0.0, 4)
    actions, _ = tick_until(p, ends)
    (report,) = ends(actions)
    assert report.name == APPROACH_STATUS and report.values["iteration"] == 4
    assert report.message.startswith("approach move")


def test_a_reference_during_the_hold_of_the_last_ends_it_done(rigid_plant_model, quintic,
                                                              ref_for):
    model = rigid_plant_model[1]
    p = physical(make_plant(rigid_plant_model), max_steps=10)
    p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for), 0.0, 0)
    tick_until(p, lambda a: p.running and p.execution.k > 1020)  # settling
    out = p.on_reference(motion(model, Q1, Q0, 1.0, quintic, ref_for), p.sim_time + 0.1, 1)
    (report,) = ends(out)
    assert report.level == "ok" and report.values["iteration"] == 0


def test_the_position_interface_runs_the_drive_servo_and_rejects_effort_fields(
        rigid_plant_model, quintic, ref_for):
    model = rigid_plant_model[1]
    p = physical(make_plant(rigid_plant_model, interface="position"))
    out = p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for), 0.0, 0)
    (rejected,) = [a for a in out if isinstance(a, RunReport)]
    assert rejected.level == "error" and EFFORT_FIELD_ERROR in rejected.message
    assert EFFORT_FIELD_ERROR == ("Trajectories with effort fields are only supported for "
                                  "controllers using the 'effort' command interface")
    assert p.pending is None
    p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for, effort=False), 0.0, 0)
    actions, _ = tick_until(p, ends)
    ex_run = p.plant._active
    # the servo: PD plus the integral of the error on the interpolated reference (no model
    # here), saturated; effort = applied torque
    e = ex_run.q_r - ex_run.q_m
    ed = ex_run.qd_r - ex_run.qd_m
    integral = ex_run.tau_cmd - (GAINS.kp * e + GAINS.kd * ed)
    lim = model.limits.effort
    assert (np.abs(integral) <= INTEGRAL_SHARE * lim + 1e-9).all()
    ki_dt = GAINS.kp * 2 * np.pi * POSITION_SERVO_INTEGRAL_HZ * 0.001
    free = (np.abs(ex_run.tau_cmd[:-1]) < lim).all(axis=1) \
        & (np.abs(integral[1:]) < INTEGRAL_SHARE * lim - 1e-9).all(axis=1)
    np.testing.assert_allclose(np.diff(integral, axis=0)[free], (ki_dt * e[:-1])[free],
                               atol=1e-9)
    np.testing.assert_allclose(ex_run.tau_applied, np.clip(ex_run.tau_cmd, -lim, lim))
    q = rows(actions)[1]
    assert np.abs(q[-1] - Q1).max() < 0.1 < np.abs(q[-1] - Q0).max()
    # holding the last point, the integral takes the PD's sag against gravity away
    ex_hold = p.plant.hold(Q1, None, 3000)
    ex_hold.advance()
    assert np.abs(ex_hold.result().q_m[-1] - Q1).max() < 1e-3


def test_gravity_compensation_holds_the_arm_without_feed_forward(rigid_plant_model):
    sag = {}
    for comp in (False, True):
        plant = make_plant(rigid_plant_model, gravity_compensation=comp)
        plant.reset(Q0)
        ex = plant.hold(Q0, None, 500)
        ex.advance()
        sag[comp] = np.abs(ex.q_m[-1] - Q0).max()
        if comp:  # the drive adds the true plant's g(q) to the PD
            g = np.array(plant.gravity(list(ex.q_m[-1])))
            pd = GAINS.kp * (ex.q_r[-1] - ex.q_m[-1]) + GAINS.kd * (ex.qd_r[-1] - ex.qd_m[-1])
            np.testing.assert_allclose(ex.tau_cmd[-1], pd + g, atol=1e-6)
            assert np.abs(g).max() > 1.0
    assert sag[False] > 10 * sag[True] and sag[True] < 1e-3


def test_joint_states_in_alphabetical_order_with_extra_joints_and_effort_units(
        rigid_plant_model, quintic, ref_for):
    model = rigid_plant_model[1]
    names = model.joint_names
    layout = JointStatesLayout(names, "alphabetical", ["z_finger", "a_finger"], [2.0, 4.0])
    p = physical(make_plant(rigid_plant_model), layout)
    assert p.joint_state_names == tuple(sorted([*names, "z_finger", "a_finger"]))
    p.on_reference(motion(model, Q0, Q1, 1.0, quintic, ref_for), 0.0, 0)
    actions, _ = tick_until(p, ends)
    js = [a for a in actions if isinstance(a, JointStates)]
    assert all(a.names == p.joint_state_names for a in js)
    _, q, qd, effort = rows(actions)
    ex = p.plant._active
    run = ex.result()
    col = {n: i for i, n in enumerate(p.joint_state_names)}
    for j, name in enumerate(names):
        np.testing.assert_array_equal(q[-run.t.size:, col[name]], run.q_m[:, j])
        np.testing.assert_allclose(effort[-run.t.size:, col[name]] * [2.0, 4.0][j],
                                   run.tau_m[:, j], rtol=1e-12)
    for extra in ("a_finger", "z_finger"):
        assert not q[:, col[extra]].any() and not qd[:, col[extra]].any()
        assert not effort[:, col[extra]].any()
    with pytest.raises(ParamsError, match=r"sim\.joint_states_order"):
        JointStatesLayout(names, "random")
    with pytest.raises(ParamsError, match=r"sim\.extra_joints"):
        JointStatesLayout(names, "model", [names[0]])


def test_the_position_servo_is_the_drives_own_stiff_pd():
    """On the position interface the JTC's gains do not act: the drive's PD is designed from the
    plant's inertia for sim.position_servo_bandwidth_hz, far stiffer than controller.kp."""
    from pathlib import Path

    from robot_path.params import load_params_file, robot_from_params
    from robot_sim.sim_params import plant_from_params

    config = Path(__file__).resolve().parents[2] / "ilc_bringup" / "config"
    params = load_params_file(config / "planar2_payload.yaml")
    robot = robot_from_params(params)
    effort = plant_from_params(params, robot)
    params["controller.command_interface"] = "position"
    position = plant_from_params(params, robot)
    assert (effort.interface, position.interface) == ("effort", "position")
    assert (position.gains.kp > 5 * effort.gains.kp).all()
    # the drive's own model feeds the servo forward (sim.position_servo_feedforward)
    assert position.drive_model is robot and effort.drive_model is None
    params["sim.position_servo_feedforward"] = False
    assert plant_from_params(params, robot).drive_model is None
    params["sim.position_servo_bandwidth_hz"] = 0.0
    with pytest.raises(ParamsError, match=r"sim\.position_servo_bandwidth_hz"):
        plant_from_params(params, robot)
