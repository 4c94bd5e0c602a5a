"""Simulator parameters (``plant.*``, ``controller.*``, ``sim.*``) and the plant they describe.

``plant.*`` is the true-plant mismatch the nominal model does not know (payload on
``plant.payload_body``, default the tip of the controlled chain; joint damping, frictionloss,
armature, link mass scale). ``controller.*`` gains: ``robot_path.gains`` (given and checked, or
designed from the model). Per-joint vectors take one value per
joint, or a single value for all joints.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from robot_path.description import chain_tip
from robot_path.gains import GAIN_PARAMS, GainReport, design_gains, inertia_range
from robot_path.gains import gains_from_params as gain_report
from robot_path.params import (
    ROBOT_PATH_PARAMS,
    ParamsError,
    ParamSpec,
    controller_period,
    get,
    path_from_params,
    vector,
)
from robot_path.path import JointPath
from robot_path.robot_model import RobotModel

from robot_sim.controller import ControllerGains
from robot_sim.joint_states_layout import JointStatesLayout
from robot_sim.noise import MeasurementNoise
from robot_sim.plant import MujocoPlant
from robot_sim.sensing import Sensing, SensorStream
from robot_sim.true_plant import (
    PlantMismatch,
    check_plant_consistency,
    joint_load,
    make_plant_xml,
)

SIM_PARAMS = (
    ParamSpec("plant.payload_mass", 0.0, "payload mass on the payload body, kg"),
    ParamSpec("plant.payload_com", [0.0, 0.0, 0.0], "payload COM in the payload body frame, m"),
    ParamSpec("plant.payload_inertia", [0.0, 0.0, 0.0],
              "payload principal inertia about its COM, kg m^2"),
    ParamSpec("plant.payload_body", "",
              "body the payload is attached to ('': the tip of the controlled chain)"),
    ParamSpec("plant.damping", [0.0], "joint viscous damping, N m s/rad (per joint or one value)"),
    ParamSpec("plant.frictionloss", [0.0], "joint dry friction, N m (per joint or one value)"),
    ParamSpec("plant.armature", [0.0], "joint rotor inertia, kg m^2 (per joint or one value)"),
    ParamSpec("plant.mass_scale", 1.0, "factor on every link mass and inertia of the plant"),
    ParamSpec("plant.link_mass_scale", [1.0],
              "factor on the mass and inertia of each joint's link (per joint or one value)"),
    ParamSpec("plant.stribeck_static", [0.0],
              "static friction, N m, >= frictionloss (0: no Stribeck effect; per joint or one)"),
    ParamSpec("plant.stribeck_velocity", [0.05],
              "Stribeck velocity, rad/s (per joint or one value)"),
    ParamSpec("plant.ripple_amplitude", [0.0],
              "position-dependent torque ripple amplitude, N m (per joint or one value)"),
    ParamSpec("plant.ripple_period", [1.0], "torque ripple period in joint position, rad"),
    *GAIN_PARAMS,
    ParamSpec("sim.noise_q_std", 0.0, "position measurement noise std, rad"),
    ParamSpec("sim.noise_qd_std", 0.0, "velocity measurement noise std, rad/s"),
    ParamSpec("sim.noise_tau_std", 0.0, "torque measurement noise std, N m"),
    ParamSpec("sim.seed", 0, "noise seed (run i uses seed + i)"),
    ParamSpec("sim.settle_time", 0.2, "time the last point is held after the reference ends, s"),
    ParamSpec("controller.max_following_error", 0.0,
              "protective stop when any |q_r - q_m| exceeds this, rad (0: off)"),
    ParamSpec("sim.joint_states_rate_hz", 0.0,
              "joint_states publish rate during a run, Hz (0: the controller rate)"),
    ParamSpec("sim.stamp_jitter_std", 0.0, "joint_states stamp jitter std, s"),
    ParamSpec("sim.drop_rate", 0.0, "fraction of joint_states lost"),
    ParamSpec("sim.torque_delay", 0.0, "lag of the measured effort behind the applied torque, s"),
    ParamSpec("sim.torque_scale_error", [0.0],
              "relative scale error of the measured effort (per joint or one value)"),
    ParamSpec("sim.torque_bias", [0.0],
              "bias of the measured effort, N m (per joint or one value)"),
    ParamSpec("sim.encoder_resolution", 0.0, "position quantization step, rad (0: none)"),
    ParamSpec("sim.joint_states_order", "model",
              "joint order of joint_states: model, or alphabetical (as a broadcaster with a URDF)"),
    ParamSpec("sim.extra_joints", "",
              "joints beyond the model's in joint_states (a list of names, or one string, "
              "comma/space separated), published at position 0, velocity 0, effort 0 (e.g. "
              "gripper fingers; '': none)"),
    ParamSpec("sim.position_servo_bandwidth_hz", 20.0,
              "bandwidth of the drive's own position servo (controller.command_interface "
              "position), Hz: its PD is designed from the plant along the path"),
    ParamSpec("sim.position_servo_feedforward", True,
              "the drive's position servo adds the inverse dynamics of its own model (the "
              "nominal one: no payload) of the reference, as industrial controllers do"),
    ParamSpec("sim.initial_path_s", 0.0,
              "where on the path (s in [0, 1]) the plant starts at rest (0: the path start)"),
)


def mismatch_from_params(params: dict[str, Any], n: int, tip: str = "tool0") -> PlantMismatch:
    """The plant mismatch for ``n`` joints; ``tip``: the payload body when
    ``plant.payload_body`` is '' (``robot_path.description.chain_tip``)."""
    spec = {s.name: s for s in SIM_PARAMS}
    return PlantMismatch(
        payload_mass=float(get(params, spec["plant.payload_mass"])),
        payload_com=np.asarray(get(params, spec["plant.payload_com"]), float),
        payload_inertia=np.asarray(get(params, spec["plant.payload_inertia"]), float),
        damping=vector(params, spec["plant.damping"], n, 0.0),
        frictionloss=vector(params, spec["plant.frictionloss"], n, 0.0),
        armature=vector(params, spec["plant.armature"], n, 0.0),
        mass_scale=float(get(params, spec["plant.mass_scale"])),
        payload_body=str(get(params, spec["plant.payload_body"])) or tip,
        link_mass_scale=vector(params, spec["plant.link_mass_scale"], n, 1.0),
        stribeck_static=vector(params, spec["plant.stribeck_static"], n, 0.0),
        stribeck_velocity=vector(params, spec["plant.stribeck_velocity"], n, 0.05),
        ripple_amplitude=vector(params, spec["plant.ripple_amplitude"], n, 0.0),
        ripple_period=vector(params, spec["plant.ripple_period"], n, 1.0),
    )


def gain_report_from_params(params: dict[str, Any], robot: RobotModel) -> GainReport:
    """The controller gains of a scenario, checked against the inertia along its path (model
    plus ``plant.armature``): ``robot_path.gains.gains_from_params``."""
    armature = vector(params, {s.name: s for s in SIM_PARAMS}["plant.armature"], robot.dof, 0.0)
    return gain_report(params, robot, path_from_params(params, robot), armature)


def gains_from_params(params: dict[str, Any], robot: RobotModel) -> ControllerGains:
    """The joint controller's PD gains: ``controller.*`` on the effort interface; on the
    position interface the drive's own servo, designed for ``sim.position_servo_bandwidth_hz``
    and ``controller.damping_ratio`` from the plant's inertia along the path (the JTC forwards
    positions; its gains do not act)."""
    spec = {s.name: s for s in (*SIM_PARAMS, *ROBOT_PATH_PARAMS)}
    if get(params, spec["controller.command_interface"]) != "position":
        report = gain_report_from_params(params, robot)
        return ControllerGains(report.kp, report.kd)
    bandwidth = float(get(params, spec["sim.position_servo_bandwidth_hz"]))
    if not bandwidth > 0:
        raise ParamsError(f"sim.position_servo_bandwidth_hz must be > 0 Hz, got {bandwidth:g}")
    zeta = float(get(params, {s.name: s for s in GAIN_PARAMS}["controller.damping_ratio"]))
    armature = vector(params, spec["plant.armature"], robot.dof, 0.0)
    inertia = inertia_range(robot, path_from_params(params, robot), armature)
    kp, kd = design_gains(inertia, controller_period(params), bandwidth, zeta,
                          robot.limits.effort)
    return ControllerGains(kp, kd)


def noise_from_params(params: dict[str, Any], run_index: int = 0) -> MeasurementNoise:
    """Noise of run ``run_index``: seeded ``sim.seed + run_index`` so runs are reproducible
    alone."""
    spec = {s.name: s for s in SIM_PARAMS}
    return MeasurementNoise(float(get(params, spec["sim.noise_q_std"])),
                            float(get(params, spec["sim.noise_qd_std"])),
                            float(get(params, spec["sim.noise_tau_std"])),
                            run_seed(params, run_index))


def settle_time(params: dict[str, Any]) -> float:
    """Time the last reference point is held after the reference ends, s."""
    return float(get(params, {s.name: s for s in SIM_PARAMS}["sim.settle_time"]))


def plant_from_params(params: dict[str, Any], robot: RobotModel) -> MujocoPlant:
    """The MuJoCo true plant of a scenario (``robot`` = nominal model, for names and limits).

    Checks first that the plant without mismatch agrees with the nominal model
    (:func:`robot_sim.true_plant.check_plant_consistency`)."""
    spec = {s.name: s for s in SIM_PARAMS}
    mismatch = mismatch_from_params(params, robot.dof, chain_tip(robot.model))
    check_plant_consistency(robot)  # nominal model vs the plant without mismatch
    xml = make_plant_xml(robot, mismatch)
    drive = {s.name: s for s in ROBOT_PATH_PARAMS}
    return MujocoPlant(xml, robot.limits, gains_from_params(params, robot),
                       noise_from_params(params, 0), controller_period(params),
                       float(get(params, spec["controller.max_following_error"])),
                       load=joint_load(mismatch, robot.dof),
                       interface=str(get(params, drive["controller.command_interface"])),
                       gravity_compensation=bool(get(params,
                                                     drive["controller.gravity_compensation"])),
                       drive_model=robot if get(params, spec["sim.position_servo_feedforward"])
                       else None)


def teleport_to_start(params: dict[str, Any]) -> bool:
    """``sim.teleport_to_start``: each run starts with the plant reset to its first point."""
    return bool(get(params, {s.name: s for s in ROBOT_PATH_PARAMS}["sim.teleport_to_start"]))


def initial_position(params: dict[str, Any], path: JointPath) -> np.ndarray:
    """The pose (rad) the plant starts at rest at: the path at ``sim.initial_path_s`` (raises
    ParamsError outside [0, 1])."""
    s = float(get(params, {p.name: p for p in SIM_PARAMS}["sim.initial_path_s"]))
    if not 0.0 <= s <= 1.0:
        raise ParamsError(f"sim.initial_path_s must be in [0, 1], got {s:g}")
    return np.asarray(path.q(s), float).ravel()


def joint_states_layout(params: dict[str, Any], robot: RobotModel) -> JointStatesLayout:
    """How joint_states are published (``sim.joint_states_order``, ``sim.extra_joints``,
    ``robot.effort_scale``)."""
    spec = {s.name: s for s in (*SIM_PARAMS, *ROBOT_PATH_PARAMS)}
    value = params.get("sim.extra_joints", spec["sim.extra_joints"].default)
    if value is None:  # a params file's [] reaches a node untyped
        value = ""
    if isinstance(value, str):
        extra = value.replace(",", " ").split()
    elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        extra = [v for v in value if v]
    else:
        raise ParamsError(f"sim.extra_joints must be joint names (a list, or one string, comma/"
                          f"space separated), got {value!r}")
    return JointStatesLayout(robot.joint_names, str(get(params, spec["sim.joint_states_order"])),
                             extra, get(params, spec["robot.effort_scale"]))


def sensing_from_params(params: dict[str, Any]) -> Sensing:
    """The joint_states sensing effects (``sim.joint_states_rate_hz`` ... ``sim.encoder_*``)."""
    spec = {s.name: s for s in SIM_PARAMS}
    return Sensing(
        rate_hz=float(get(params, spec["sim.joint_states_rate_hz"])),
        stamp_jitter_std=float(get(params, spec["sim.stamp_jitter_std"])),
        drop_rate=float(get(params, spec["sim.drop_rate"])),
        torque_delay=float(get(params, spec["sim.torque_delay"])),
        torque_scale_error=np.asarray(get(params, spec["sim.torque_scale_error"]), float),
        torque_bias=np.asarray(get(params, spec["sim.torque_bias"]), float),
        encoder_resolution=float(get(params, spec["sim.encoder_resolution"])),
    )


def check_sensing(params: dict[str, Any], dt: float, n: int) -> Sensing:
    """The sensing settings, checked against the controller period ``dt`` (s) and ``n`` joints
    (raises ``robot_sim.sensing.SensingError``)."""
    sensing = sensing_from_params(params)
    sensing.decimation(dt)
    sensing.per_joint(n)
    return sensing


def sensor_stream(params: dict[str, Any], execution, run_index: int) -> SensorStream:
    """The joint_states of run ``run_index`` of ``execution`` (a ``robot_sim.plant.Execution``),
    seeded from the run seed."""
    plant = execution._plant
    return SensorStream(sensing_from_params(params), plant.dt, execution.n_samples, plant.dof,
                        run_seed(params, run_index))


def run_seed(params: dict[str, Any], run_index: int) -> int:
    """Noise seed of run ``run_index``: ``sim.seed + run_index``."""
    return int(get(params, {s.name: s for s in SIM_PARAMS}["sim.seed"])) + run_index
