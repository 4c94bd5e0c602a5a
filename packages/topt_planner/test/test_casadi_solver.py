"""Cross-check of the reachability sweeps against the casadi solvers of benchmarks/ on the same
discretized problem."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from robot_path.path import JointPath
from robot_path.time_law import TimeLaw
from topt_planner.planner import PlannerSettings, TimeOptimalPlanner
from topt_planner.reachability import max_violation, solve_reachability

SPEC = importlib.util.spec_from_file_location(
    "casadi_solver", Path(__file__).resolve().parents[3] / "benchmarks" / "casadi_solver.py")
casadi_solver = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(casadi_solver)
solve_casadi = casadi_solver.solve_casadi


def _problem(robot, path, n, **settings):
    planner = TimeOptimalPlanner(robot, path, PlannerSettings(grid_intervals=n, **settings))
    return planner, planner.rows(np.zeros_like(planner.coef.g), None)


def _duration(planner, b):
    return TimeLaw.from_profile(planner.grid, b).duration


@pytest.mark.parametrize("n", [40, 120])
def test_ipopt_agrees_with_reachability_on_planar2(planar2, planar2_path, n):
    planner, rows = _problem(planar2, planar2_path, n)
    ref = solve_reachability(rows, planner.b_max, planner.ds)
    res = solve_casadi(rows, planner.b_max, planner.ds, "ipopt")
    assert ref.ok and res.ok, res.message
    assert res.info["status"] == "Solve_Succeeded" and res.info["max_violation"] <= 1e-8
    t_ref, t_ipopt = _duration(planner, ref.b), _duration(planner, res.b)
    assert t_ipopt == pytest.approx(t_ref, rel=1e-7)
    assert np.max(np.abs(res.b - ref.b)) <= 1e-5 * np.max(ref.b)


def test_ipopt_bounds_the_greedy_sweep_on_ur5e(ur5e, ur5e_path):
    """Near zero-inertia points the sweep may be slower than the convex optimum (never faster);
    the gap vanishes as the grid is refined."""
    gaps = {}
    for n in (40, 60, 240):
        planner, rows = _problem(ur5e, ur5e_path, n)
        ref = solve_reachability(rows, planner.b_max, planner.ds)
        res = solve_casadi(rows, planner.b_max, planner.ds, "ipopt")
        assert ref.ok and res.ok, res.message
        assert max_violation(rows, ref.b, planner.b_max, planner.ds)[0] <= 1e-12
        gaps[n] = _duration(planner, ref.b) / _duration(planner, res.b) - 1.0
    print("relative gap reachability - ipopt:", gaps)
    assert all(-1e-9 <= g <= 1e-4 for g in gaps.values()), gaps
    assert gaps[240] <= 1e-6 and gaps[240] < gaps[60], gaps


def test_double_integrator_all_solvers_agree(double_integrator):
    """No zero-inertia points: every solver returns the same (analytic) optimum."""
    path = JointPath(np.array([[0.0], [1.5]]), double_integrator.joint_names)
    planner, rows = _problem(double_integrator, path, 40)
    expected = 2.0 * np.sqrt(1.5 / 4.0)
    ref = solve_reachability(rows, planner.b_max, planner.ds)
    assert _duration(planner, ref.b) == pytest.approx(expected, rel=1e-12)
    for solver in ("ipopt", "fatrop", "highs"):
        res = solve_casadi(rows, planner.b_max, planner.ds, solver)
        assert res.ok, f"{solver}: {res.message}"
        assert _duration(planner, res.b) == pytest.approx(expected, rel=1e-6), solver


def test_lp_and_fatrop_on_planar2(planar2, planar2_path):
    planner, rows = _problem(planar2, planar2_path, 40)
    t_ref = _duration(planner, solve_reachability(rows, planner.b_max, planner.ds).b)
    for solver in ("highs", "fatrop"):
        res = solve_casadi(rows, planner.b_max, planner.ds, solver)
        assert res.ok, f"{solver}: {res.message}"
        assert _duration(planner, res.b) == pytest.approx(t_ref, rel=1e-6), solver


def test_infeasible_and_bad_arguments(planar2, planar2_path):
    planner, rows = _problem(planar2, planar2_path, 40, effort_scale=0.5)
    res = solve_casadi(rows, planner.b_max, planner.ds, "highs")
    assert not res.ok and "casadi highs failed" in res.message
    with pytest.raises(ValueError, match="unknown casadi solver 'gurobi'"):
        solve_casadi(rows, planner.b_max, planner.ds, "gurobi")
    with pytest.raises(ValueError, match=r"b_max \(41,\)"):
        solve_casadi(rows, planner.b_max[:-1], planner.ds, "ipopt")
