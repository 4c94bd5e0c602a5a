"""Shared helpers of the robot_sim tests: a planar2 true plant and rest-to-rest references."""

from __future__ import annotations

import numpy as np
import pytest
from robot_path.reference import JointReference
from robot_sim.controller import ControllerGains
from robot_sim.noise import MeasurementNoise
from robot_sim.plant import MujocoPlant
from robot_sim.true_plant import PlantMismatch, make_plant_xml, true_plant_model

# A planar2 plant with payload, armature and heavier links, but no damping/frictionloss (the
# plant's inverse dynamics is then exactly pinocchio's rnea on the same XML).
RIGID_MISMATCH = PlantMismatch(
    payload_mass=0.5,
    payload_com=[0.02, 0.0, 0.01],
    payload_inertia=[1e-3, 1e-3, 1e-3],
    armature=[0.05, 0.03],
    mass_scale=1.05,
)
GAINS = ControllerGains.uniform(2, kp=400.0, kd=40.0)


def quintic_motion(q0, q1, duration: float, dt: float = 0.001):
    """Rest-to-rest quintic from ``q0`` to ``q1`` (rad) sampled every ``dt``: t, q, qd, qdd."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    t = np.arange(round(duration / dt) + 1) * dt
    s = t / duration
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    dp = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ddp = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    d = q1 - q0
    return t, q0 + p[:, None] * d, dp[:, None] * d, ddp[:, None] * d


def reference_for(model, t, q, qd, qdd, effort=None) -> JointReference:
    """JointReference of ``model``'s joints with feed-forward ``effort`` (default: its T)."""
    if effort is None:
        effort = model.inverse_dynamics(q, qd, qdd)
    return JointReference(model.joint_names, t, q, qd, qdd, effort=effort)


@pytest.fixture(scope="session")
def quintic():
    """The :func:`quintic_motion` helper."""
    return quintic_motion


@pytest.fixture(scope="session")
def ref_for():
    """The :func:`reference_for` helper."""
    return reference_for


@pytest.fixture(scope="session")
def rigid_plant_model():
    """(true-plant XML, oracle RobotModel) of planar2 with RIGID_MISMATCH."""
    return make_plant_xml("planar2", RIGID_MISMATCH), true_plant_model(
        "planar2", None, RIGID_MISMATCH
    )


@pytest.fixture
def make_plant(rigid_plant_model):
    """Factory of a planar2 rigid true plant with optional noise."""
    xml, model = rigid_plant_model

    def factory(noise: MeasurementNoise | None = None, gains: ControllerGains = GAINS):
        return MujocoPlant(xml, model.limits, gains, noise)

    return factory
