"""Eq. 7 with plain norms (SOCP, Clarabel): checked against IPOPT on the smooth dual problem, the
cases where a norm switches a term off exactly, scale-freedom, and failures naming the joint."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from ilc_learner.correction import CorrectionWeights, solve_correction
from ilc_learner.correction_socp import (
    CorrectionSolveError,
    PaperCorrectionSolver,
    paper_objective,
)


def data(m: int = 12, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A smooth mismatch with noise for 3 joints of different sizes, and a previous alpha."""
    s = np.linspace(0, 1, m)
    rng = np.random.default_rng(seed)
    d = np.column_stack([np.sin(3 * s), 5 * s**2, -2 + s]) + 0.2 * rng.standard_normal((m, 3))
    return d, 0.7 * d + 0.3 * rng.standard_normal((m, 3))


def dual_by_ipopt(d: np.ndarray, p: np.ndarray, w: CorrectionWeights
                  ) -> tuple[np.ndarray, np.ndarray]:
    """alpha and the optimal value per joint from IPOPT on the dual of eq. 7.

    min_a sum_i g_i ||c_i - B_i a|| = max sum_i c_i'u_i s.t. ||u_i||^2 <= g_i^2 and
    sum_i B_i'u_i = 0: smooth constraints (regular where active, as g_i > 0), and alpha is the
    multiplier of the equality (stationarity in u_i: c_i - B_i alpha = 2 mu_i u_i)."""
    m, n = d.shape
    diff = np.diff(np.eye(m), axis=0)
    alpha, value = np.zeros((m, n)), np.zeros(n)
    for j in range(n):
        terms = [(1.0, np.eye(m), d[:, j]), (w.g1, np.eye(m), np.zeros(m)),
                 (w.g2, np.eye(m), p[:, j]), (w.g3, diff, np.zeros(m - 1))]
        terms = [t for t in terms if t[0] > 0]
        us = [ca.SX.sym(f"u{i}", b.shape[0]) for i, (_, b, _) in enumerate(terms)]
        f = -sum(ca.dot(ca.DM(c), u) for (_, _, c), u in zip(terms, us))
        eq = sum(ca.mtimes(ca.DM(b.T), u) for (_, b, _), u in zip(terms, us))
        balls = [ca.sumsqr(u) - g**2 for (g, _, _), u in zip(terms, us)]
        solver = ca.nlpsol("dual", "ipopt", {"x": ca.vertcat(*us), "f": f,
                                             "g": ca.vertcat(eq, *balls)},
                           {"ipopt.tol": 1e-14, "ipopt.bound_relax_factor": 0.0,
                            "ipopt.print_level": 0, "print_time": 0})
        k = len(balls)
        r = solver(x0=0, lbg=np.r_[np.zeros(m), np.full(k, -np.inf)], ubg=np.zeros(m + k))
        assert solver.stats()["return_status"] == "Solve_Succeeded"
        alpha[:, j] = np.asarray(r["lam_g"]).ravel()[:m]
        value[j] = -float(r["f"])
    return alpha, value


@pytest.mark.parametrize("w", [CorrectionWeights(0.1, 0.3, 0.8), CorrectionWeights(0.2, 0.4, 2.0),
                               CorrectionWeights(0.0, 0.5, 4.0), CorrectionWeights(0.0, 0.0, 0.3),
                               CorrectionWeights(0.0, 0.0, 50.0)])
@pytest.mark.parametrize("seed", [3, 4])
def test_matches_ipopt_on_the_dual(w: CorrectionWeights, seed: int) -> None:
    d, p = data(seed=seed)
    alpha = PaperCorrectionSolver(w, tolerance=1e-12).solve(d, p)
    ref, value = dual_by_ipopt(d, p, w)
    np.testing.assert_allclose(alpha, ref, rtol=0.0, atol=1e-6)
    # primal value = dual value (strong duality): both solvers at the optimum
    np.testing.assert_allclose(paper_objective(alpha, d, p, w), value, rtol=1e-9, atol=1e-12)
    # and the default tolerance is within 1e-5 of the data scale
    default = PaperCorrectionSolver(w).solve(d, p)
    assert np.abs(default - ref).max() < 1e-5 * np.abs(d).max()


def test_a_norm_switches_a_term_off_exactly() -> None:
    """Plain norms: a weight >= 1 on the tie to 0 or to alpha_prev wins outright (triangle
    inequality), one below 1 loses outright; the squared form shrinks proportionally."""
    d, p = data(41)
    solve = lambda w: PaperCorrectionSolver(w).solve(d, p)  # noqa: E731
    tol = 1e-6 * np.abs(d).max()
    np.testing.assert_allclose(solve(CorrectionWeights(g2=1.5)), p, atol=tol)  # no learning
    np.testing.assert_allclose(solve(CorrectionWeights(g2=0.6)), d, atol=tol)  # all learned
    np.testing.assert_allclose(solve(CorrectionWeights(g1=1.2)), 0.0, atol=tol)
    np.testing.assert_allclose(solve(CorrectionWeights(g1=0.9)), d, atol=tol)
    squared = solve_correction(d, p, CorrectionWeights(g2=1.5))
    np.testing.assert_allclose(squared, (d + 1.5 * p) / 2.5)  # strictly between
    # below the threshold ||D d|| / ||D'D d|| (about 0.6 for these noisy joints) g3 does not
    # smooth at all; the squared form smooths for any g3 > 0
    dd = np.diff(d, axis=0)
    dtdd = np.zeros_like(d)
    dtdd[:-1] -= dd
    dtdd[1:] += dd
    threshold = np.linalg.norm(dd, axis=0) / np.linalg.norm(dtdd, axis=0)
    g3 = 0.9 * threshold.min()
    np.testing.assert_allclose(solve(CorrectionWeights(g3=g3)), d, atol=tol)
    assert np.abs(solve_correction(d, None, CorrectionWeights(g3=g3)) - d).max() > 0.01
    # a large g3 makes alpha constant: the c minimizing ||d - c||, the mean of each joint
    flat = solve(CorrectionWeights(g3=1e3))
    np.testing.assert_allclose(flat, np.tile(d.mean(axis=0), (41, 1)), atol=tol)


def test_scale_free_and_joints_independent() -> None:
    d, p = data(31)
    w = CorrectionWeights(0.1, 0.4, 3.0)
    exact = dict(tolerance=1e-12)
    solver = PaperCorrectionSolver(w, **exact)
    alpha = solver.solve(d, p)
    scale = np.array([1e3, 1.0, 1e-3])
    np.testing.assert_allclose(solver.solve(d * scale, p * scale) / scale, alpha, atol=1e-6)
    for j in range(3):
        alone = PaperCorrectionSolver(w, **exact).solve(d[:, j:j + 1], p[:, j:j + 1])
        np.testing.assert_allclose(alone[:, 0], alpha[:, j], atol=1e-6)
    # the kept solver takes new data of the same shape (only the cone data change)
    d2, p2 = data(31, seed=9)
    np.testing.assert_allclose(solver.solve(d2, p2),
                               PaperCorrectionSolver(w, **exact).solve(d2, p2), atol=1e-9)
    # no previous correction = a zero one
    np.testing.assert_allclose(solver.solve(d, None), solver.solve(d, np.zeros_like(d)),
                               atol=1e-9)


def test_zero_data_and_a_single_grid_point() -> None:
    w = CorrectionWeights(0.2, 0.5, 1.0)
    zero = PaperCorrectionSolver(w).solve(np.zeros((21, 2)), None)
    assert np.abs(zero).max() < 1e-9
    # M = 1: the weighted median of d (weight 1), 0 (g1) and p (g2) on a line
    one = PaperCorrectionSolver(CorrectionWeights(0.6, 0.6, 5.0))
    np.testing.assert_allclose(one.solve(np.array([[2.0, 2.0]]), np.array([[-1.0, 1.0]])),
                               [[0.0, 1.0]], atol=1e-8)


def test_a_failed_solve_names_the_joint() -> None:
    """Three interior-point iterations solve the all-zero joint but not the other one."""
    d, _ = data()
    d2 = np.column_stack([np.zeros(d.shape[0]), d[:, 1]])
    solver = PaperCorrectionSolver(CorrectionWeights(0.1, 0.3, 0.8), max_iterations=3)
    with pytest.raises(CorrectionSolveError, match="joint 'elbow' not solved: conic solver "
                                                   "status MaxIterations"):
        solver.solve(d2, None, ["shoulder", "elbow"])
    assert issubclass(CorrectionSolveError, ValueError)  # refused like any bad run


def test_an_optimum_at_the_apex_is_solved_with_relaxed_tolerances() -> None:
    """A wrist whose residual the identification explains: the optimum is alpha ~ 0, where
    Clarabel stalls at the default 1e-10 (captured from the learning benchmark, ur5_urdf); the
    relaxed second solve is still IPOPT's optimum on the dual to 1e-6 of the data scale."""
    d, p = (c[:, None] for c in np.loadtxt(Path(__file__).parent / "data" /
                                           "socp_apex_wrist.csv", delimiter=",", unpack=True))
    w = CorrectionWeights(0.0, 0.5, 2.0)  # the shipped weights
    alpha = PaperCorrectionSolver(w).solve(d, p, ["wrist_1_joint"])
    ref, value = dual_by_ipopt(d, p, w)
    scale = np.abs(d).max()
    assert np.abs(alpha - ref).max() < 1e-6 * scale
    assert paper_objective(alpha, d, p, w)[0] == pytest.approx(value[0], rel=1e-7)


def test_rejects_bad_input() -> None:
    d, p = data()
    solver = PaperCorrectionSolver(CorrectionWeights(g3=1.0))
    bad = d.copy()
    bad[4, 1] = np.inf
    with pytest.raises(ValueError, match="dtau at grid point 4 joint 1 is not finite"):
        solver.solve(bad, p)
    with pytest.raises(ValueError, match=r"alpha_prev has shape \(11, 3\), expected \(12, 3\)"):
        solver.solve(d, p[:11])
    with pytest.raises(ValueError, match="2 joint names for 3 joints"):
        solver.solve(d, p, ["a", "b"])
    with pytest.raises(TypeError, match="CorrectionWeights"):
        PaperCorrectionSolver((0.0, 0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tolerance"):
        PaperCorrectionSolver(CorrectionWeights(), tolerance=0.0)
