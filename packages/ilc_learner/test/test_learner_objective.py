"""``learner.objective``: the learner solves eq. 7 (plain norms) or the squared form on the same
dtau; the parameter is validated; a failed conic solve is refused naming the joint."""

from __future__ import annotations

import numpy as np
import pytest
from ilc_learner.correction import CorrectionWeights, solve_correction
from ilc_learner.correction_socp import CorrectionSolveError, PaperCorrectionSolver
from ilc_learner.learner import ModelCorrectionLearner
from ilc_learner.learner_params import learner_from_params
from robot_path.params import ParamsError
from robot_path.path_correction import PathCorrection

W = CorrectionWeights(0.0, 0.5, 2.0)


def s_mismatch(s: np.ndarray) -> np.ndarray:
    return np.column_stack([1.0 + 2.0 * np.sin(2 * np.pi * s), -0.5 + np.cos(np.pi * s)])


def test_both_objectives_solve_the_same_binned_mismatch(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, mismatch=s_mismatch, tau_noise=0.2, seed=2)
    prev = PathCorrection(np.linspace(0, 1, 201), s_mismatch(np.linspace(0, 1, 201)) * 0.8,
                          robot.joint_names, 0)
    paper = ModelCorrectionLearner(robot, path, W, 20.0, 201, objective="paper")
    squared = ModelCorrectionLearner(robot, path, W, 20.0, 201)
    rp = paper.learn(sr.run, sr.reference, prev, 1)
    rs = squared.learn(sr.run, sr.reference, prev, 1)
    dtau = rp.diagnostics.dtau_grid
    np.testing.assert_array_equal(dtau, rs.diagnostics.dtau_grid)  # objective-independent
    np.testing.assert_allclose(rp.correction.alpha,
                               PaperCorrectionSolver(W).solve(dtau, prev.alpha), atol=1e-9)
    np.testing.assert_allclose(rs.correction.alpha, solve_correction(dtau, prev.alpha, W),
                               atol=1e-12)
    ideal = s_mismatch(np.linspace(0, 1, 201))
    assert np.abs(rp.correction.alpha - ideal).max() < 0.15  # measured 0.11 N m (squared 0.20)
    assert np.abs(rp.correction.alpha - rs.correction.alpha).max() > 1e-3  # not the same problem


def test_objective_parameter(robot, path) -> None:
    assert learner_from_params({}, robot, path).objective == "squared"
    assert learner_from_params({}, robot, path).paper_solver is None
    lrn = learner_from_params({"learner.objective": "paper", "learner.gamma2": 0.7}, robot, path)
    assert lrn.objective == "paper" and lrn.paper_solver.weights == CorrectionWeights(0, 0.7, 10)
    with pytest.raises(ParamsError, match=r"'learner\.objective' must be one of squared, "
                                          r"paper, got 'l1'"):
        learner_from_params({"learner.objective": "l1"}, robot, path)
    with pytest.raises(ParamsError, match=r"'learner\.objective' must be a string"):
        learner_from_params({"learner.objective": 2}, robot, path)
    with pytest.raises(ValueError, match="objective must be one of squared, paper"):
        ModelCorrectionLearner(robot, path, W, objective="Paper")


def test_failed_solve_is_refused_naming_the_joint(robot, path, make_run) -> None:
    sr = make_run(scale=4.0, mismatch=s_mismatch)
    lrn = ModelCorrectionLearner(robot, path, W, 20.0, 201, objective="paper")
    lrn.paper_solver = PaperCorrectionSolver(W, max_iterations=1)
    with pytest.raises(CorrectionSolveError, match="joint 'joint1' not solved"):
        lrn.learn(sr.run, sr.reference, None, 0)
