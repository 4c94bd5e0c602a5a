"""Solver of the discretized time-optimal problem by reachability analysis (TOPP-RA sweeps).

Problem (arrays from :mod:`topt_planner.constraints`)::

    minimize    sum_k 2 ds_k / (sqrt(b_k) + sqrt(b_(k+1)))
    subject to  b_(k+1) = b_k + 2 ds_k a_k,  b_0 = b_N = 0,
                lo[k] <= P[k] a_k + Q[k] b_k <= hi[k],   0 <= b_k <= b_max[k].

The objective decreases in every b_k and the constraints couple only (b_k, b_(k+1)). When every
row, written in (b_k, b_(k+1)), has coefficients of opposite sign (the next reachable b grows with
b_k), the feasible set is a lattice and the optimum is its pointwise largest profile (Pham & Pham
2018, TOPP-RA), found exactly in two O(N) sweeps:

1. backward: the largest controllable ``K_k = max {b_k : exists a_k, b_(k+1) <= K_(k+1)}``;
2. forward: from b_0 = 0 take the largest ``a_k`` that keeps ``b_(k+1) <= K_(k+1)``.

Rows with coefficients of equal sign occur only within about 2 ds of a "zero-inertia" point
(the path-inertia m_j or q'_j of the binding joint crosses zero, so the row bounds b_k + b_(k+1)).
There the greedy profile is still feasible but can be slightly slower than the optimum of the
convex problem, by a relative amount that vanishes as N grows (the casadi cross-check,
``benchmarks/solvers.py``, compares them).

Each stage is a 2-variable LP. Every row gives a lower bound ``a >= L0 + L1 b`` and an upper bound
``a <= U0 + U1 b``. The largest b of stage k alone (``S_k``, without the coupling) is the largest
root of the concave piecewise-linear ``f(b) = min_j U_j(b) - max_i L_i(b)``; it is found for all
stages at once by Newton's method from above, which is exact on piecewise-linear functions and
ends after a few steps (the last step solves the active pair of rows exactly). The coupling to
``K_(k+1)`` gives ``K_k = min(S_k, min_i (A_ki K_(k+1) + B_ki))``, a scalar recurrence (the forward
sweep is one too), run in a plain loop that mostly evaluates one precomputed piece per stage (see
:func:`_scalar_sweep`). The result is checked row by row afterwards; a failure comes back as a
:class:`ReachabilityResult` with the stage and the binding constraints, never as an exception.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field

import numpy as np

from topt_planner.constraints import B_CAP, StageRows

_P_EPS = 1e-10
_FEAS_TOL = 1e-7
_NEWTON_STEPS = 50


@dataclass(frozen=True)
class ReachabilityResult:
    """Outcome of :func:`solve_reachability` (and of the casadi cross-check solvers).

    ``b`` ``(N+1,)`` and ``a`` ``(N,)`` are set when ``ok``; otherwise ``stage`` (interval index)
    and ``message`` say where and why the problem is infeasible.
    """

    ok: bool
    b: np.ndarray | None
    a: np.ndarray | None
    message: str = ""
    _: KW_ONLY
    stage: int = -1
    constraints: tuple[str, ...] = ()
    info: dict = field(default_factory=dict)


def _bounds_on_a(rows: StageRows, ds: np.ndarray):
    """Lower ``a >= L0 + L1 b`` and upper ``a <= U0 + U1 b`` bounds per stage, plus flat rows.

    Column ``R`` of the lower bounds is ``a >= -b / (2 ds)``, which keeps ``b_(k+1) >= 0``.
    """
    P, Q, lo, hi = rows.P, rows.Q, rows.lo, rows.hi
    pos = P > _P_EPS
    neg = P < -_P_EPS
    flat = ~(pos | neg)
    inv = 1.0 / np.where(flat, 1.0, P)
    slope = np.where(flat, 0.0, -Q * inv)
    with np.errstate(invalid="ignore"):
        lo_a = np.where(pos, lo * inv, np.where(neg, hi * inv, -np.inf))
        hi_a = np.where(pos, hi * inv, np.where(neg, lo * inv, np.inf))
    lo_a[np.isnan(lo_a)] = -np.inf
    hi_a[np.isnan(hi_a)] = np.inf
    L0 = np.concatenate([lo_a, np.zeros((P.shape[0], 1))], axis=1)
    L1 = np.concatenate([slope, -1.0 / (2.0 * ds[:, None])], axis=1)
    return L0, L1, hi_a, slope, flat


def _b_only_bounds(rows: StageRows, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on b from rows with P ~ 0: ``lo <= Q b <= hi``."""
    n = rows.P.shape[0]
    b_lo = np.zeros(n)
    b_hi = np.full(n, np.inf)
    if not flat.any():
        return b_lo, b_hi
    Q = np.where(flat, rows.Q, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(Q > 0, rows.hi / Q, np.where(Q < 0, rows.lo / Q, np.inf))
        dn = np.where(Q > 0, rows.lo / Q, np.where(Q < 0, rows.hi / Q, -np.inf))
    zero_q = flat & (np.abs(rows.Q) <= _P_EPS) & ((rows.lo > 0) | (rows.hi < 0))
    up = np.where(zero_q, -np.inf, np.where(np.isnan(up), np.inf, up))
    dn = np.where(np.isnan(dn), -np.inf, dn)
    return np.maximum(b_lo, dn.max(axis=1)), np.minimum(b_hi, up.min(axis=1))


def _gap(L0, L1, U0, U1, b):
    """``f(b) = min_j U_j(b) - max_i L_i(b)`` per stage and its slope (of the active pair)."""
    lv = L0 + L1 * b[:, None]
    uv = U0 + U1 * b[:, None]
    i = np.argmax(lv, axis=1)
    j = np.argmin(uv, axis=1)
    r = np.arange(b.size)
    lmax, umin = lv[r, i], uv[r, j]
    with np.errstate(invalid="ignore"):
        f = umin - lmax
        slope = U1[r, j] - L1[r, i]
    f = np.where(np.isposinf(umin), np.inf, f)
    tol = 1e-12 * np.maximum(1.0, np.maximum(np.abs(lmax), np.where(np.isfinite(umin),
                                                                   np.abs(umin), 0.0)))
    return f, slope, tol


def _newton_root(L0, L1, U0, U1, b0, idx, sign):
    """Largest (``sign=-1``, from above) or smallest (``sign=+1``) root of f, from ``b0``.

    Works on the stages ``idx`` (where ``f(b0) < 0``). Returns b per stage, NaN where f has no
    root on that side (the stage is infeasible there).
    """
    b = b0.copy()
    out = np.full(b0.size, np.nan)
    active = np.arange(b0.size)
    for _ in range(_NEWTON_STEPS):
        if active.size == 0:
            break
        k = idx[active]
        f, slope, tol = _gap(L0[k], L1[k], U0[k], U1[k], b[active])
        done = f >= -tol
        out[active[done]] = b[active[done]]
        # A slope of the wrong sign (or zero) means f < 0 all the way on this side: no root.
        wrong = ~done & ~(sign * slope > 0)
        keep = ~done & ~wrong
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(keep, -f / np.where(keep, slope, 1.0), 0.0)
        b[active] = b[active] + step
        active = active[keep]
    if active.size:  # not converged (never observed): exact pair enumeration for those stages
        k = idx[active]
        out[active] = _pair_root(L0[k], L1[k], U0[k], U1[k], sign)
    return out


def _pair_root(L0, L1, U0, U1, sign):
    """Root of f by enumerating every (lower, upper) pair: slow, exact fallback."""
    rho = U0[:, None, :] - L0[:, :, None]
    sigma = U1[:, None, :] - L1[:, :, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = rho / -sigma
    if sign < 0:
        cand = np.where(sigma < -1e-15, ratio, np.inf).reshape(L0.shape[0], -1)
        r = np.nanmin(cand, axis=1)
    else:
        cand = np.where(sigma > 1e-15, ratio, -np.inf).reshape(L0.shape[0], -1)
        r = np.nanmax(cand, axis=1)
    return np.where(np.isfinite(r), r, np.nan)


def static_bounds(L0, L1, U0, U1, b_lo, b_hi):
    """Interval ``[lo_k, hi_k]`` of b where stage k alone admits some a (hi < lo: none)."""
    start = np.minimum(b_hi, B_CAP)
    f, _, tol = _gap(L0, L1, U0, U1, start)
    hi = start.copy()
    need = np.flatnonzero(f < -tol)
    if need.size:
        root = _newton_root(L0, L1, U0, U1, start[need], need, -1.0)
        hi[need] = np.where(np.isnan(root), -np.inf, root)
    lo = b_lo.copy()
    f, _, tol = _gap(L0, L1, U0, U1, b_lo)
    need = np.flatnonzero(f < -tol)
    if need.size:
        root = _newton_root(L0, L1, U0, U1, b_lo[need], need, 1.0)
        lo[need] = np.where(np.isnan(root), np.inf, np.maximum(root, b_lo[need]))
    return lo, hi


def solve_reachability(rows: StageRows, b_max: np.ndarray, ds: np.ndarray) -> ReachabilityResult:
    """Solve the problem in the module docstring; shapes: rows ``(N, R)``, b_max ``(N+1,)``."""
    N = rows.P.shape[0]
    L0, L1, U0, U1, flat = _bounds_on_a(rows, ds)
    b_lo, b_hi = _b_only_bounds(rows, flat)
    b_hi = np.minimum(b_hi, b_max[:-1])
    static_lo, static_hi = static_bounds(L0, L1, U0, U1, b_lo, b_hi)

    # Pairs (lower i, b_(k+1) <= K): b <= A K + B with A = 1 / (1 + 2 ds L1_i) when that is > 0.
    den = 1.0 + 2.0 * ds[:, None] * L1
    use = (den > 1e-12) & np.isfinite(L0)
    A = np.where(use, 1.0 / np.where(use, den, 1.0), 0.0)
    B = np.where(use, -2.0 * ds[:, None] * np.where(use, L0, 0.0) * A, np.inf)
    use &= B < static_hi[:, None]  # A > 0 and K >= 0: a piece with B >= S_k never binds
    K = _backward(A, B, use, static_hi)
    bad = np.flatnonzero(K[:-1] < np.maximum(static_lo, 0.0) - _FEAS_TOL * np.maximum(1.0, K[:-1]))
    if bad.size:
        k = int(bad[-1])
        return _failure(rows, k, L0, L1, U0, U1, ds, K, "no feasible path velocity")

    # Forward sweep: b_(k+1) = min(K_(k+1), min_j (C_kj b_k + D_kj)), over 0 <= b_k <= K_k.
    C = 1.0 + 2.0 * ds[:, None] * U1
    D = 2.0 * ds[:, None] * U0
    live = np.isfinite(D)
    D = np.where(live, D, np.inf)
    live &= np.minimum(D, C * K[:-1, None] + D) < K[1:, None]
    b_arr = _forward(C, D, live, K)
    b_arr[N] = 0.0
    a = (b_arr[1:] - b_arr[:-1]) / (2.0 * ds)
    return _verify(rows, b_arr, a, b_max, ds, L0, L1, U0, U1, K)


def _lowest_piece(X: np.ndarray, Y: np.ndarray, x: np.ndarray):
    """The piece lowest at ``x_k`` per stage and the interval of x where it stays lowest.

    Returns ``(slope, offset, lo, hi)``, each ``(N,)``: ``slope x + offset = min_i (X_ki x + Y_ki)``
    for every ``lo_k <= x <= hi_k`` (lines: the set where one is lowest is an interval).
    """
    r = np.arange(x.size)
    c = np.argmin(X * x[:, None] + Y, axis=1)
    xc, yc = X[r, c], Y[r, c]
    dA = xc[:, None] - X
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (Y - yc[:, None]) / dA  # piece i is below the lowest one beyond x = t
        hi = np.where(dA > 0, t, np.inf).min(axis=1)
        lo = np.where(dA < 0, t, -np.inf).max(axis=1)
    # Equal slopes: the lowest at x is lowest everywhere. No piece (offset +inf): min = +inf.
    unused = np.isposinf(yc)
    return xc, yc, np.where(unused, -np.inf, lo), np.where(unused, np.inf, hi)


def _scalar_sweep(X: np.ndarray, Y: np.ndarray, cap: np.ndarray, x_last: float,
                  backward: bool) -> np.ndarray:
    """The recurrence ``x_k = max(floor, min(cap_k, min_i (X_ki x_prev + Y_ki)))``.

    ``backward``: ``x_prev = x_(k+1)`` from ``x_N = x_last``, floor -inf (result ``(N+1,)``;
    once -inf, the problem is infeasible and the rest stays -inf); else ``x_prev = x_(k-1)`` from
    ``x_0 = x_last``, floor 0. The loop is sequential, but the min over the pieces is not done
    piece by piece: for each stage the pieces lowest at two guesses of ``x_prev`` (the previous
    stage's cap, and 0) are found with numpy together with the interval of x where each stays
    lowest; the loop evaluates the one whose interval holds the actual ``x_prev`` and falls back
    to the full min over all pieces only outside them (exact either way).
    """
    N = X.shape[0]
    floor = -np.inf if backward else 0.0
    guess = np.append(cap[1:], x_last) if backward else np.insert(cap[:-1], 0, x_last)
    guess = np.where(np.isfinite(guess), np.maximum(guess, 0.0), 0.0)
    cands = [[a.tolist() for a in _lowest_piece(X, Y, f * guess)] for f in (1.0, 0.0)]
    (x1, y1, l1, h1), (x2, y2, l2, h2) = cands
    cl = cap.tolist()
    out = [0.0] * (N + 1)
    prev = x_last
    if backward:
        out[N] = prev
        order = range(N - 1, -1, -1)
    else:
        out[0] = prev
        order = range(N)
    for k in order:
        v = cl[k]
        if l1[k] <= prev <= h1[k]:
            w = x1[k] * prev + y1[k]
        elif l2[k] <= prev <= h2[k]:
            w = x2[k] * prev + y2[k]
        elif prev == -np.inf:
            out[: k + 1] = [-np.inf] * (k + 1)
            break
        else:
            w = float((X[k] * prev + Y[k]).min())
        if w < v:
            v = w
        if v < floor:
            v = floor
        if backward:
            out[k] = v
        else:
            out[k + 1] = v
        prev = v
    return np.array(out)


def _backward(A, B, use, static_hi) -> np.ndarray:
    """``K_N = 0``, ``K_k = min(S_k, min_i (A_ki K_(k+1) + B_ki))`` over the used pieces."""
    return _scalar_sweep(np.where(use, A, 0.0), np.where(use, B, np.inf), static_hi, 0.0, True)


def _forward(C, D, live, K) -> np.ndarray:
    """``b_0 = 0``, ``b_(k+1) = max(0, min(K_(k+1), min_j (C_kj b_k + D_kj)))``."""
    return _scalar_sweep(np.where(live, C, 0.0), np.where(live, D, np.inf), K[1:], 0.0, False)


def max_violation(rows: StageRows, b: np.ndarray, b_max: np.ndarray, ds: np.ndarray
                  ) -> tuple[float, int]:
    """Largest relative violation of a profile ``b`` (``(N+1,)``) and its stage.

    Rows are scaled by their range (at least 1), node bounds ``0 <= b <= b_max`` by
    ``max(b_max, 1)``; 0 means feasible.
    """
    a = (b[1:] - b[:-1]) / (2.0 * ds)
    val = rows.P * a[:, None] + rows.Q * b[:-1, None]
    rng = rows.hi - rows.lo
    scale = np.maximum(np.where(np.isfinite(rng), np.abs(rng), 1.0), 1.0)
    with np.errstate(invalid="ignore"):
        viol = np.maximum(rows.lo - val, val - rows.hi) / scale
    viol = np.where(np.isnan(viol), -np.inf, viol).max(axis=1) if viol.size else np.zeros(a.size)
    node = np.maximum(b - b_max, -b)[:-1] / np.maximum(b_max[:-1], 1.0)  # node k -> stage k
    worst = np.maximum(viol, node)
    k = int(np.argmax(worst))
    return float(worst[k]) + 0.0, k  # + 0.0: no "-0.0"


def _verify(rows, b, a, b_max, ds, L0, L1, U0, U1, K) -> ReachabilityResult:
    """Check every row at the solution; relative tolerance on the row's range."""
    worst, k = max_violation(rows, b, b_max, ds)
    if worst > 1e-6:
        return _failure(rows, k, L0, L1, U0, U1, ds, K,
                        f"solution violates a constraint by {worst:.2e} (relative)")
    return ReachabilityResult(True, b, a)


def _failure(rows, k, L0, L1, U0, U1, ds, K, what) -> ReachabilityResult:
    """Explain an infeasible stage k: the pair of bounds on a that leaves no b >= 0."""
    labels_lo = [*rows.labels, "non-negative path velocity"]
    labels_up = list(rows.labels)
    b = 0.0
    lower = L0[k] + L1[k] * b
    upper = U0[k] + U1[k] * b
    i = int(np.argmax(lower))
    j = int(np.argmin(upper)) if upper.size else -1
    names = [labels_lo[i]]
    if j >= 0 and labels_up[j] not in names:
        names.append(labels_up[j])
    if K[k + 1] <= 0.0 and lower[i] > (K[k + 1] - b) / (2 * ds[k]):
        names.append("stopping at the end of the path")
    return ReachabilityResult(False, None, None,
                              f"{what} at stage {k}: {' conflicts with '.join(names)}",
                              stage=k, constraints=tuple(names))
