"""Hybrid identification: recovery on an exactly parametric plant, consistency under noise, the
residual alpha vanishing when the mismatch is parametric (real pinocchio, the learner's filter)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from ilc_learner.correction import CorrectionWeights
from ilc_learner.identification import ParametricIdentifier
from ilc_learner.learner import ModelCorrectionLearner
from robot_path.measured_run import MeasuredRun
from robot_path.parametric import (
    ParametricCorrection,
    ParametricError,
    consistency_problem,
    phi_to_pseudo,
    transform_phi,
)
from robot_path.path import JointPath
from robot_path.path_correction import PathCorrection
from robot_path.reference import JointReference
from robot_path.robot_model import load_robot

UR5E_WAYPOINTS = np.array([[-1.20, -2.20, 2.00, -1.50, -1.57, 0.00],
                           [-0.60, -0.40, 0.20, -1.00, -1.20, 0.40],
                           [0.00, -2.20, 2.00, -1.40, -1.40, 0.80],
                           [0.60, -0.40, 0.20, -1.00, -1.20, 1.20],
                           [1.20, -2.20, 2.00, -1.50, -1.57, 1.60]])
MASS, COM = 5.0, np.array([0.02, -0.01, 0.06])


@pytest.fixture(scope="module")
def ur5e():
    robot = load_robot("ur5e")
    return robot, JointPath(UR5E_WAYPOINTS, robot.joint_names)


def true_mismatch(robot, mass=MASS, com=COM) -> ParametricCorrection:
    inertia = pin.Inertia(mass, com, np.diag([0.006, 0.005, 0.004]))
    n = robot.dof
    return ParametricCorrection(robot.joint_names, "tool0", inertia.toDynamicParameters(),
                                np.linspace(4.0, 0.8, n), np.linspace(2.0, 0.4, n),
                                np.linspace(0.3, 0.04, n))


def hybrid_learner(robot, path, regularization=1e-4):
    return ModelCorrectionLearner(robot, path, CorrectionWeights(g3=2.0), cutoff_hz=40.0,
                                  identifier=ParametricIdentifier(robot, "tool0",
                                                                  regularization))


def test_recovers_payload_mass_and_com_on_an_exactly_parametric_plant(ur5e, synthesize_for):
    robot, path = ur5e
    truth = true_mismatch(robot)
    plant = truth.apply(robot)  # the measured torque is exactly nominal + parametric mismatch
    learner = hybrid_learner(robot, path)
    for i, scale in enumerate((0.5, 1.0)):  # two runs of different speed, accumulated
        syn = synthesize_for(plant, path, scale=scale)
        res = learner.learn(syn.run, syn.reference, None, i)
    ident = res.parametric
    assert abs(ident.payload_mass / MASS - 1.0) < 0.01, ident.payload_mass
    assert np.linalg.norm(ident.payload_com - COM) < 0.01 * np.linalg.norm(COM), ident.payload_com
    assert not consistency_problem(ident.payload)
    # Coulomb and viscous friction are correlated on two runs of one path (the ridge splits
    # their sum); the torque they predict together is checked by the residual test below.


def test_residual_alpha_vanishes_when_the_mismatch_is_parametric(ur5e, synthesize_for):
    robot, path = ur5e
    plant = true_mismatch(robot).apply(robot)
    syn = synthesize_for(plant, path, scale=1.0)
    hybrid = hybrid_learner(robot, path).learn(syn.run, syn.reference, None, 0)
    alpha_only = ModelCorrectionLearner(robot, path, CorrectionWeights(g3=2.0),
                                        cutoff_hz=40.0).learn(syn.run, syn.reference, None, 0)
    assert alpha_only.alpha_norm > 0.9 * alpha_only.dtau_norm  # the paper's alpha learns it all
    assert hybrid.dtau_norm > 5.0  # N m: a large mismatch ...
    assert hybrid.alpha_norm < 0.01 * hybrid.dtau_norm  # ... explained by the parameters
    assert hybrid.residual_norm < 0.01 * hybrid.dtau_norm


def test_identified_parameters_stay_physically_consistent_under_noise(ur5e, synthesize_for):
    robot, path = ur5e
    # a light payload, no friction, much torque noise: the plain least squares is not consistent
    truth = true_mismatch(robot, mass=0.05, com=np.array([0.0, 0.0, 0.01]))
    truth = ParametricCorrection(truth.joint_names, "tool0", truth.payload,
                                 np.zeros(robot.dof), np.zeros(robot.dof), np.zeros(robot.dof))
    syn = synthesize_for(truth.apply(robot), path, scale=1.0, tau_noise=3.0, seed=3)
    ident = ParametricIdentifier(robot, "tool0", regularization=1e-8)
    motion_learner = hybrid_learner(robot, path, 1e-8)
    motion_learner.identifier = ident
    res = motion_learner.learn(syn.run, syn.reference, None, 0)
    _, atb, ata = ident.sums()
    scale = float(np.mean(np.diag(ata)))
    plain = np.linalg.solve(ata + (1e-8 + 1e-12) * scale * np.eye(ident.n_params), atb)
    inconsistent = (np.linalg.eigvalsh(phi_to_pseudo(plain[:10]))[0] < 0) or (plain[10:] < 0).any()
    assert inconsistent, "the test needs data whose plain estimate is inconsistent"
    p = res.parametric
    assert not consistency_problem(p.payload), consistency_problem(p.payload)
    assert p.payload_mass >= 0
    assert (p.coulomb >= 0).all() and (p.viscous >= 0).all() and (p.armature >= 0).all()

    def cost(theta):
        return 0.5 * theta @ (ata + (1e-8 + 1e-12) * scale * np.eye(theta.size)) @ theta \
            - atb @ theta

    theta = np.concatenate([transform_phi(p.payload, ident._placement), p.coulomb, p.viscous,
                            p.armature])
    clipped = np.concatenate([plain[:10] * 0.0, np.maximum(plain[10:], 0.0)])  # feasible
    assert cost(theta) <= cost(clipped) + 1e-12 * abs(cost(clipped))
    assert cost(theta) >= cost(plain) - 1e-12 * abs(cost(plain))  # the unconstrained minimum


def test_apply_adds_exactly_what_predict_says(ur5e):
    robot, _ = ur5e
    truth = true_mismatch(robot)
    ident = ParametricIdentifier(robot, "tool0")
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, (5, robot.dof)) for _ in range(3))
    corrected = truth.apply(robot)
    expected = corrected.inverse_dynamics(q, qd, qdd) - robot.inverse_dynamics(q, qd, qdd)
    # predict uses a smoothed sign (tanh(qd / 0.01 rad/s)): the sign to 1e-8 for |qd| > 0.1
    got = ident.predict(truth, q, qd, qdd)
    fast = np.abs(qd) > 0.1
    np.testing.assert_allclose(got[fast], expected[fast], atol=1e-6)


def test_a_given_regressor_gives_what_the_samples_give(ur5e):
    # The learner computes the regressor once per run and hands it to add and predict.
    robot, _ = ur5e
    truth = true_mismatch(robot)
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.uniform(-1, 1, (40, robot.dof)) for _ in range(3))
    dtau = rng.normal(size=(40, robot.dof))
    own, given = ParametricIdentifier(robot, "tool0"), ParametricIdentifier(robot, "tool0")
    y = given.regressor(q, qd, qdd)
    own.add(q, qd, qdd, dtau, iteration=0)
    given.add(q, qd, qdd, dtau, iteration=0, regressor=y)
    np.testing.assert_array_equal(own.solve(0).vector(), given.solve(0).vector())
    np.testing.assert_array_equal(own.predict(truth, q, qd, qdd),
                                  given.predict(truth, q, qd, qdd, regressor=y))
    with pytest.raises(ValueError, match=r"regressor has shape \(39, 6, 28\), expected "
                                         r"\(40, 6, 28\)"):
        given.add(q, qd, qdd, dtau, iteration=1, regressor=y[1:])


def test_identifier_refuses_an_unknown_payload_body(ur5e):
    robot, _ = ur5e
    with pytest.raises(ValueError, match="payload body 'gripper' is not a frame"):
        ParametricIdentifier(robot, "gripper")


def test_a_hold_identifies_the_payloads_holding_torque_and_keeps_alpha(ur5e):
    """The safe start's hold: a reference at rest at the path start. Its torques identify the
    payload's gravity at that pose (no motion: nothing else is excited), and alpha is carried
    over (a hold says nothing about alpha along the path)."""
    robot, path = ur5e
    truth = true_mismatch(robot)
    plant = truth.apply(robot)
    t = np.arange(1001) * 1e-3  # 1 s at rest at s = 0
    q = np.repeat(path.q(np.zeros(1)), t.size, 0)
    zero = np.zeros_like(q)
    reference = JointReference(robot.joint_names, t, q, zero, zero,
                               effort=robot.inverse_dynamics(q, zero, zero))
    run = MeasuredRun(robot.joint_names, t, q, zero.copy(), plant.inverse_dynamics(q, zero, zero),
                      q_ref=q)
    grid = np.linspace(0.0, 1.0, 201)
    previous = PathCorrection(grid, np.column_stack([np.sin(np.pi * grid)] * robot.dof),
                              robot.joint_names, 3)
    res = hybrid_learner(robot, path).learn(run, reference, previous, 4)
    np.testing.assert_allclose(res.correction.alpha, previous.alpha, atol=1e-12)
    assert res.correction.iteration == 4
    holding = plant.inverse_dynamics(q[:1], zero[:1], zero[:1]) - robot.inverse_dynamics(
        q[:1], zero[:1], zero[:1])  # the payload's gravity torque at the start pose, N m
    predicted = res.parametric.apply(robot).inverse_dynamics(q[:1], zero[:1], zero[:1]) - \
        robot.inverse_dynamics(q[:1], zero[:1], zero[:1])
    assert np.abs(holding).max() > 5.0  # the payload weighs on the pose
    np.testing.assert_allclose(predicted, holding, atol=0.01 * np.abs(holding).max())
    assert res.parametric.payload_mass == pytest.approx(MASS, rel=0.1)
    assert not consistency_problem(res.parametric.payload)


def test_a_restored_identifier_goes_on_exactly_and_a_repeated_run_replaces_its_first_try(
        ur5e, synthesize_for):
    robot, path = ur5e
    plant = true_mismatch(robot).apply(robot)
    runs = [synthesize_for(plant, path, scale=s, tau_noise=0.5, seed=k)
            for k, s in enumerate((0.4, 0.7, 1.0, 0.85))]

    def learn(lrn, k):
        return lrn.learn(runs[k].run, runs[k].reference, None, k).parametric.vector()

    straight = hybrid_learner(robot, path)
    expected = [learn(straight, k) for k in range(4)]
    # Restarted after run 2 (3 runs: one folded into the base, two apart), from its state only
    first = hybrid_learner(robot, path)
    for k in range(3):
        learn(first, k)
    state = first.identifier.state()
    assert state.blocks.shape[0] == 1 + 2 and state.iteration == 2
    again = hybrid_learner(robot, path)
    again.identifier.restore(state)
    np.testing.assert_array_equal(learn(again, 3), expected[3])  # bit-identical sums
    # A restart whose correction on disk is older (run 2 not confirmed): run 2 is dropped
    older = hybrid_learner(robot, path)
    older.identifier.restore(state, through=1)
    assert older.identifier.iteration == 1
    np.testing.assert_array_equal(learn(older, 2), expected[2])
    with pytest.raises(ParametricError, match="fold runs up to 0"):
        hybrid_learner(robot, path).identifier.restore(state, through=-1)
    # A repeated run 3 with other data replaces run 3's first try instead of adding to it
    learn(straight, 3)
    np.testing.assert_array_equal(straight.identifier.solve(3).vector(), expected[3])
    replaced = straight.learn(runs[0].run, runs[0].reference, None, 3).parametric.vector()
    assert not np.allclose(replaced, expected[3])
    with pytest.raises(ValueError, match="folded into the identification already"):
        straight.identifier.add(np.zeros((1, robot.dof)), np.zeros((1, robot.dof)),
                                np.zeros((1, robot.dof)), np.zeros((1, robot.dof)), iteration=0)


def test_friction_the_plant_lacks_is_taken_off_the_nominal_model(ur5e, synthesize_for):
    """A nominal model with more friction than the plant (a description's friction the plant does
    not show): the identified friction goes negative down to minus the nominal one, so the
    payload is identified as it is instead of absorbing the friction, and the total stays >= 0."""
    robot, path = ur5e
    n = robot.dof
    nominal = robot.with_friction(np.full(n, 2.0), np.full(n, 1.0))  # the plant: robot + payload
    truth = ParametricCorrection(robot.joint_names, "tool0",
                                 pin.Inertia(MASS, COM, np.diag([0.006, 0.005, 0.004]))
                                 .toDynamicParameters(), np.zeros(n), np.zeros(n), np.zeros(n))
    plant = truth.apply(robot)
    learner = hybrid_learner(nominal, path)
    for i, scale in enumerate((0.5, 1.0)):
        syn = synthesize_for(plant, path, scale=scale)
        res = learner.learn(syn.run, syn.reference, None, i)
    p = res.parametric
    assert (p.coulomb < -1.0).all(), p.coulomb  # most of the nominal 2 N m taken off
    assert (nominal.coulomb + p.coulomb >= 0).all() and (nominal.viscous + p.viscous >= 0).all()
    assert (p.armature >= 0).all()  # the nominal armature is 0: its bound stays 0
    assert abs(p.payload_mass / MASS - 1.0) < 0.01, p.payload_mass
    assert np.linalg.norm(p.payload_com - COM) < 0.02 * np.linalg.norm(COM), p.payload_com
