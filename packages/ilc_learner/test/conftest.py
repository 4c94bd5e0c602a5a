"""Fixtures: the planar2 model, a path, and measured runs synthesized from the model itself.

A run is synthesized from a made-up time law ``b(s) = scale * sin(pi s)`` (starts and stops with
a finite path acceleration, like a time-optimal motion): the reference is sampled with
``sample_path_motion`` (as the planner does) and the "measured" run is the same motion at the
uniform controller period, perfectly tracked, optionally preceded/followed by samples at rest,
with ``tau_m = T(q, qd, qdd)`` of the model plus a planted mismatch and seeded noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from robot_path.measured_run import MeasuredRun
from robot_path.path import JointPath
from robot_path.reference import JointReference
from robot_path.robot_model import RobotModel, load_robot
from robot_path.time_law import TimeLaw, sample_path_motion

DT = 1e-3


@dataclass(frozen=True)
class SyntheticRun:
    reference: JointReference
    run: MeasuredRun
    s: np.ndarray  # true path coordinate of each run sample
    law: TimeLaw


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return load_robot("planar2")


@pytest.fixture(scope="session")
def path(robot: RobotModel) -> JointPath:
    return JointPath(np.array([[0.0, 0.0], [0.6, -0.4], [1.2, 0.5]]), robot.joint_names)


def synthesize(robot: RobotModel, path: JointPath, scale: float = 4.0, pre: float = 0.2,
               post: float = 0.2, mismatch: Callable[[np.ndarray], np.ndarray] | None = None,
               q_noise: float = 0.0, tau_noise: float = 0.0, seed: int = 0,
               profile: Callable[[np.ndarray], np.ndarray] | None = None) -> SyntheticRun:
    """Reference and measured run; ``mismatch(s) -> (K, n)`` N m is added to the torque."""
    grid = np.linspace(0.0, 1.0, 201)
    b = scale * (np.sin(np.pi * grid) if profile is None else profile(grid))
    law = TimeLaw.from_profile(grid, b)
    t, s, q, qd, qdd = sample_path_motion(path, law, DT)
    reference = JointReference(robot.joint_names, t, q, qd, qdd,
                               effort=robot.inverse_dynamics(q, qd, qdd))
    n_move = t.size - 1  # drop the last (shorter) step: the run is sampled uniformly
    n_pre, n_post = round(pre / DT), round(post / DT) + 1
    n = robot.dof
    tr = np.arange(-n_pre, n_move + n_post) * DT
    qr = np.vstack([np.repeat(q[:1], n_pre, 0), q[:n_move], np.repeat(q[-1:], n_post, 0)])
    rest_pre, rest_post = np.zeros((n_pre, n)), np.zeros((n_post, n))
    qdr = np.vstack([rest_pre, qd[:n_move], rest_post])
    qddr = np.vstack([rest_pre, qdd[:n_move], rest_post])
    sr = np.concatenate([np.zeros(n_pre), s[:n_move], np.ones(n_post)])
    tau = robot.inverse_dynamics(qr, qdr, qddr)
    if mismatch is not None:
        tau = tau + mismatch(sr)
    rng = np.random.default_rng(seed)
    q_m = qr + q_noise * rng.standard_normal(qr.shape)
    tau_m = tau + tau_noise * rng.standard_normal(tau.shape)
    run = MeasuredRun(robot.joint_names, tr, q_m, qdr.copy(), tau_m, q_ref=qr)
    return SyntheticRun(reference, run, sr, law)


@pytest.fixture(scope="session")
def make_run(robot: RobotModel, path: JointPath) -> Callable[..., SyntheticRun]:
    def factory(**kwargs) -> SyntheticRun:
        return synthesize(robot, path, **kwargs)
    return factory


@pytest.fixture(scope="session")
def synthesize_for() -> Callable[..., SyntheticRun]:
    """:func:`synthesize` for any model and path: ``synthesize_for(robot, path, **kwargs)``."""
    return synthesize
