"""The discretized time-optimal problem solved with casadi: the cross-check of the planner's sweeps.

Same problem as :mod:`topt_planner.reachability` (same :class:`StageRows`, ``b_max`` and grid).
Variables are ``b_1 .. b_(N-1)``; ``b_0 = b_N = 0`` are constants (sqrt'(0) is infinite), and
``a_k = (b_(k+1) - b_k) / (2 ds_k)`` is eliminated, so every stage row becomes a linear constraint
on ``(b_k, b_(k+1))``. Solvers:

- ``ipopt``: the convex NLP ``min sum 2 ds_k / (sqrt(b_k) + sqrt(b_(k+1)))`` (generic sparse
  interior point);
- ``fatrop``: the same NLP as an optimal-control problem (state b_k, control a_k, one stage per
  interval; casadi detects the stage structure) for fatrop's structure-exploiting interior point;
- ``highs``: the LP ``max sum b_k``. Where the largest profile is the same at every
  node (it is, unless a "zero-inertia" point makes the next reachable b decrease with b_k), it
  maximizes every b_k at once and is the time-optimal one.

Each returns a :class:`~topt_planner.reachability.ReachabilityResult` whose ``info`` holds
``solver``, ``status``, ``build_s`` (problem construction, s), ``solve_s`` (s) and ``iterations``.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
from topt_planner.constraints import StageRows
from topt_planner.reachability import ReachabilityResult, max_violation

SOLVERS = ("ipopt", "fatrop", "highs")
# Not offered: clp solves the LP too, but writes its log to stdout and casadi cannot silence it.


def _linear_constraints(rows: StageRows, ds: np.ndarray):
    """Stage rows as ``lbg <= G x <= ubg`` with x = b_1..b_(N-1): triplets and bounds."""
    N, R = rows.P.shape
    k = np.repeat(np.arange(N), R)
    coef_k = (rows.Q - rows.P / (2.0 * ds[:, None])).ravel()  # multiplies b_k
    coef_k1 = (rows.P / (2.0 * ds[:, None])).ravel()          # multiplies b_(k+1)
    lo, hi = rows.lo.ravel(), rows.hi.ravel()
    keep = ~(np.isneginf(lo) & np.isposinf(hi))
    row_id = np.cumsum(keep) - 1
    ri, ci, vi = [], [], []
    for col, coef in ((k - 1, coef_k), (k, coef_k1)):  # b_k is column k - 1 of x
        sel = keep & (col >= 0) & (col <= N - 2) & (coef != 0.0)
        ri.append(row_id[sel])
        ci.append(col[sel])
        vi.append(coef[sel])
    G = ca.DM.triplet(np.concatenate(ri).tolist(), np.concatenate(ci).tolist(),
                      np.concatenate(vi).tolist(), int(keep.sum()), N - 1)
    return G, lo[keep], hi[keep]


def _objective(b: ca.MX | ca.SX, ds: np.ndarray):
    sq = ca.sqrt(ca.vertcat(0, b, 0))
    return ca.sum1(ca.DM(2.0 * ds) / (sq[:-1] + sq[1:]))


def _initial_guess(b_max: np.ndarray) -> np.ndarray:
    return 0.1 * np.minimum(b_max[1:-1], 1.0)


def _solve_ipopt(rows, b_max, ds, tol, max_iter):
    G, lbg, ubg = _linear_constraints(rows, ds)
    x = ca.MX.sym("b", rows.P.shape[0] - 1)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": tol,
            "ipopt.constr_viol_tol": tol, "ipopt.max_iter": max_iter}
    solver = ca.nlpsol("topt_ipopt", "ipopt", {"x": x, "f": _objective(x, ds),
                                               "g": ca.mtimes(G, x)}, opts)
    args = {"x0": _initial_guess(b_max), "lbx": 0.0, "ubx": b_max[1:-1], "lbg": lbg, "ubg": ubg}
    return solver, args, lambda sol: np.array(sol["x"]).ravel()


def _solve_fatrop(rows, b_max, ds, tol, max_iter):
    """Stage k = 1..N-1: state b_k, control a_k; gap b_(k+1) = b_k + 2 ds_k a_k; end b_N = 0.

    Variables in stage order ``w = (b_1, a_1, ..., b_(N-1), a_(N-1), b_N)`` and constraints in
    stage order (gap, then the stage's rows) are what casadi's structure detection needs; all
    constraints are linear, built as one sparse matrix.
    """
    N = rows.P.shape[0]
    P, Q, lo, hi = rows.P, rows.Q, rows.lo, rows.hi
    finite = ~(np.isneginf(lo) & np.isposinf(hi))
    xi = 2 * np.arange(N)        # index of b_(k+1) in w, k = 0..N-1
    ui = 2 * np.arange(N - 1) + 1  # index of a_(k+1)
    ri, ci, vi, lbg, ubg, eq = [], [], [], [], [], []
    m = 0

    def add(cols, vals, lb, ub, equality):
        nonlocal m
        for c, v in zip(cols, vals):
            if v != 0.0:
                ri.append(m)
                ci.append(int(c))
                vi.append(float(v))
        lbg.append(lb)
        ubg.append(ub)
        eq.append(equality)
        m += 1

    for k in range(1, N):  # stage k: state b_k = w[xi[k-1]], control a_k = w[ui[k-1]]
        add((xi[k], xi[k - 1], ui[k - 1]), (1.0, -1.0, -2.0 * ds[k]), 0.0, 0.0, True)
        if k == 1:  # interval 0 (b_0 = 0, a_0 = b_1 / (2 ds_0)) constrains b_1 only
            for r in np.flatnonzero(finite[0]):
                add((xi[0],), (P[0, r] / (2.0 * ds[0]),), lo[0, r], hi[0, r], False)
        for r in np.flatnonzero(finite[k]):
            add((ui[k - 1], xi[k - 1]), (P[k, r], Q[k, r]), lo[k, r], hi[k, r], False)
    add((xi[N - 1],), (1.0,), 0.0, 0.0, True)
    nw = 2 * N - 1
    A = ca.DM.triplet(ri, ci, vi, m, nw)
    w = ca.SX.sym("w", nw)
    X, U = w[0::2], w[1::2]
    sx = ca.sqrt(X[:-1])
    nxt = ca.sqrt(X[:-2] + ca.DM(2.0 * ds[1:-1]) * U[:-1])  # stage cost sees only (b_k, a_k)
    f = 2.0 * ds[0] / sx[0] + ca.sum1(ca.DM(2.0 * ds[1:-1]) / (sx[:-1] + nxt)) \
        + 2.0 * ds[-1] / sx[-1]
    lbx = np.full(nw, -np.inf)
    ubx = np.full(nw, np.inf)
    lbx[xi[:-1]] = 0.0
    ubx[xi[:-1]] = b_max[1:-1]
    x0 = np.zeros(nw)
    x0[xi[:-1]] = _initial_guess(b_max)
    opts = {"structure_detection": "auto", "equality": eq, "print_time": False,
            "fatrop": {"print_level": 0, "tol": tol, "constr_viol_tol": tol,
                       "max_iter": max_iter}}
    solver = ca.nlpsol("topt_fatrop", "fatrop", {"x": w, "f": f, "g": ca.mtimes(A, w)}, opts)
    args = {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    return solver, args, lambda sol: np.array(sol["x"]).ravel()[xi[:-1]]


def _solve_lp(rows, b_max, ds, tol):
    G, lbg, ubg = _linear_constraints(rows, ds)
    n = rows.P.shape[0] - 1
    H = ca.Sparsity(n, n)
    opts = {"highs": {"output_flag": False, "primal_feasibility_tolerance": tol,
                      "dual_feasibility_tolerance": tol}}
    solver = ca.conic("topt_highs", "highs", {"h": H, "a": G.sparsity()}, opts)
    args = {"h": ca.DM(H), "g": -np.ones(n), "a": G, "lba": lbg, "uba": ubg, "lbx": 0.0,
            "ubx": b_max[1:-1]}
    return solver, args, lambda sol: np.array(sol["x"]).ravel()


def solve_casadi(rows: StageRows, b_max: np.ndarray, ds: np.ndarray, solver: str = "ipopt",
                 tol: float = 1e-10, max_iter: int = 3000) -> ReachabilityResult:
    """Solve the problem of :func:`~topt_planner.reachability.solve_reachability` with casadi.

    Args:
        rows: stage rows ``(N, R)``; b_max: node bounds ``(N+1,)``; ds: interval lengths ``(N,)``.
        solver: one of :data:`SOLVERS`.
        tol: solver tolerance (optimality and constraint violation).
        max_iter: iteration limit of the NLP solvers.
    """
    if solver not in SOLVERS:
        raise ValueError(f"unknown casadi solver '{solver}', choose one of {SOLVERS}")
    N = rows.P.shape[0]
    if N < 2 or b_max.shape != (N + 1,) or ds.shape != (N,):
        raise ValueError(f"need N >= 2 stages with b_max ({N + 1},) and ds ({N},), got "
                         f"{b_max.shape} and {ds.shape}")
    t0 = time.perf_counter()
    if solver == "ipopt":
        fn, args, unpack = _solve_ipopt(rows, b_max, ds, tol, max_iter)
    elif solver == "fatrop":
        fn, args, unpack = _solve_fatrop(rows, b_max, ds, tol, max_iter)
    else:
        fn, args, unpack = _solve_lp(rows, b_max, ds, tol)
    t1 = time.perf_counter()
    try:
        sol = fn(**args)
        error = ""
    except RuntimeError as e:  # casadi raises when a conic solver fails
        sol, error = None, str(e).strip().splitlines()[-1]
    t2 = time.perf_counter()
    stats = fn.stats()
    info = {"solver": solver, "status": str(stats.get("return_status", error or "?")),
            "build_s": t1 - t0, "solve_s": t2 - t1, "iterations": stats.get("iter_count")}
    if sol is None or not stats.get("success", False):
        return ReachabilityResult(False, None, None,
                                  f"casadi {solver} failed: {info['status']} {error}".strip(),
                                  info=info)
    b = np.concatenate([[0.0], unpack(sol), [0.0]])
    b = np.maximum(b, 0.0)  # interior-point round-off below the bound
    worst, k = max_violation(rows, b, b_max, ds)
    info["max_violation"] = worst
    a = (b[1:] - b[:-1]) / (2.0 * ds)
    if worst > 1e-6:
        return ReachabilityResult(False, None, None,
                                  f"casadi {solver} solution violates a constraint at stage {k} "
                                  f"by {worst:.2e} (relative)", stage=k, info=info)
    return ReachabilityResult(True, b, a, info=info)
