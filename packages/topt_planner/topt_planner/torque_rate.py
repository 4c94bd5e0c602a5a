"""Torque-rate-limited time-optimal path tracking by sequential convex programming (no ROS).

The motion uses :class:`robot_path.smooth_time_law.SmoothTimeLaw`: node variables ``b_k = sd^2``
and ``a_k = sdd`` (1/s^2), a linear in s inside interior intervals, constant jerk from and to rest
in the first and last interval. Then, along the path, every quantity at the fraction ``lam`` of
interval k is linear in the four node variables ``(b_k, a_k, b_(k+1), a_(k+1))``
(:func:`point_weights`), and so is the feed-forward torque, built by the planner's own
:func:`~topt_planner.constraints.torque_rows` (``T + alpha`` + friction, viscous linearized)::

    tau(lam) = P a(lam) + Q b(lam) + offset(lam)

Constraints (per joint j, N m, rad/s, rad/s^2):

* consistency ``b_(k+1) = b_k + ds (a_k + a_(k+1))`` (interior), ``b_1 = 1.5 ds a_1`` and
  ``b_(N-1) = -1.5 ds a_(N-1)`` (ends), all linear;
* torque and acceleration limits at the nodes (relaxed by ``interval_tolerance``) and exactly at
  the interval midpoints; velocity limits at the nodes and midpoints: linear;
* torque rate ``|dtau/dt| = |dtau/ds| sqrt(b) <= L_j`` at both ends of every interior interval,
  with ``dtau/ds`` from the quadratic in s through tau at lam = 0, 1/2, 1 (linear in the node
  variables); on the end intervals (constant jerk, duration ``3 ds / sqrt(b_1)``) the exact
  rate at rest, ``m a_1 sqrt(b_1) / (3 ds)``, and at the node, with the coefficient derivatives
  by central differences. Coulomb friction enters both with the sign smoothed along the path
  (:func:`robot_path.path_dynamics.smoothed_coulomb_sign`, set by the planner in the path
  coefficients): an offset in s like gravity, so its rate is exact in these rows (the exact
  sign would step at every velocity reversal and at rest, which no time law can smooth).

Convexification: ``|D| sqrt(b) <= L`` is ``|D| <= L / sqrt(b)`` with D linear and ``L / sqrt(b)``
convex; its tangent at the previous iterate ``b_bar`` lies below it everywhere, so

    |D| <= (L / sqrt(b_bar)) (3/2 - b / (2 b_bar))

is an *inner* (conservative) linear approximation: every solution of the subproblem satisfies
the true rate constraint, whatever b_bar is (it also bounds b < 3 b_bar, a natural trust region).
The objective, the duration ``sum 2 ds / (sqrt(b_k) + sqrt(b_(k+1)))`` (``3 ds / sqrt(b)`` on the
end intervals), is convex; each subproblem minimizes its linearization (an LP, HiGHS through
``casadi.conic``; by row generation over a working set of near-active rows, see
:meth:`RateSCP.solve_lp`, the same solution as with all rows). From the second iterate on the
previous iterate is feasible for the subproblem, so an Armijo line search on the exact duration
along the segment (inside the convex subproblem set) makes the duration decrease monotonically.
The first linearization point is the reachability (bang-bang) solution; if that subproblem is
infeasible, b_bar is divided by 4 (a slower profile always meets the rate limit, see
docs/torque_rate.md) up to 6 times. SCP stops
when the relative duration change is below ``tolerance`` or after ``max_iterations`` (the last
iterate is feasible either way). The final profile is re-checked with the exact (nonlinear)
expressions; a violation or an infeasible subproblem comes back as a failure naming the joint and
the path position.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from robot_path.path_dynamics import PathCoefficients

from topt_planner.constraints import acceleration_rows, torque_rows

_B_FLOOR = 1e-9
# row generation of the subproblems (scaled row excess, see RateSCP._scaled_excess)
WORK_MARGIN = 0.05  # rows this close to active at the current iterate start in the working set
ADD_MARGIN = 1e-3  # with the violated rows, add those this close to active
ROW_TOLERANCE = 1e-9  # a row outside the working set counts as violated beyond this
MAX_ROUNDS = 12  # then the full LP
SPREAD = 2  # with a violated row, add its group's rows this many intervals to either side
# (doubled every round: a rate-limited arc the working set misses is covered in log rounds)


@dataclass(frozen=True)
class RateProblem:
    """Data of the torque-rate-limited problem on the grid ``s`` (``(N+1,)``).

    ``nodes`` / ``mids``: path coefficients at the N+1 nodes and the N interval midpoints;
    ``alpha_nodes`` / ``alpha_mids``: the correction there (N m); ``effort``, ``acceleration``
    (may be inf), ``rate`` (N m/s, inf = no limit): per joint; ``b_max`` (``(N+1,)``) and
    ``b_mid_max`` (``(N,)``): velocity bounds on sd^2; ``tolerance``: torque/acceleration overshoot
    allowed at the nodes (``interval_tolerance``).
    """

    s: np.ndarray
    nodes: PathCoefficients
    mids: PathCoefficients
    alpha_nodes: np.ndarray
    alpha_mids: np.ndarray
    effort: np.ndarray
    acceleration: np.ndarray
    rate: np.ndarray
    b_max: np.ndarray
    b_mid_max: np.ndarray
    joint_names: tuple[str, ...]
    tolerance: float = 0.0


@dataclass
class RateResult:
    """Outcome of :func:`solve_torque_rate`: node ``b`` and ``a`` when ``ok``, else ``message``
    with the joint and path position ``failed_s``."""

    ok: bool
    b: np.ndarray | None = None
    a: np.ndarray | None = None
    message: str = ""
    failed_s: float = float("nan")
    iterations: int = 0
    durations: list[float] = field(default_factory=list)
    converged: bool = False
    info: dict = field(default_factory=dict)


def point_weights(ds: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Weights ``(N, 4)`` of a(lam) and b(lam) on ``(b_k, a_k, b_(k+1), a_(k+1))`` per interval."""
    N = ds.size
    wa = np.zeros((N, 4))
    wb = np.zeros((N, 4))
    wa[:, 1], wa[:, 3] = 1.0 - lam, lam
    wb[:, 0] = 1.0
    wb[:, 1] = ds * (2.0 * lam - lam * lam)
    wb[:, 3] = ds * lam * lam
    mu = 1.0 - lam
    wa[0], wb[0] = (0, 0, 0, np.cbrt(lam)), (0, 0, lam ** (4 / 3), 0)
    wa[-1], wb[-1] = (0, np.cbrt(mu), 0, 0), (mu ** (4 / 3), 0, 0, 0)
    return wa, wb


def _take(coef: PathCoefficients, index) -> PathCoefficients:
    return PathCoefficients(**{k: getattr(coef, k)[index] for k in coef.__dataclass_fields__})


class RowLabels:
    """What each row of :meth:`RateSCP.rows` bounds: ``labels[code[r]]`` and ``joint[r]`` (-1 =
    no joint). Indexing gives ``(label, joint)``; stored as arrays, built without a Python object
    per row."""

    def __init__(self, labels: list[str], code: np.ndarray, joint: np.ndarray,
                 block: np.ndarray) -> None:
        self.labels = labels
        self.code = code
        self.joint = joint
        self.block = block  # which group of rows (one kind, one expression, all intervals)

    def __len__(self) -> int:
        return self.code.size

    def __getitem__(self, r: int) -> tuple[str, int]:
        return self.labels[int(self.code[r])], int(self.joint[r])

    def __iter__(self):
        return (self[r] for r in range(len(self)))

    def is_(self, label: str) -> np.ndarray:
        """Boolean mask of the rows with ``label``."""
        return self.code == self.labels.index(label) if label in self.labels else \
            np.zeros(self.code.size, bool)


class _Rows:
    """Rows ``lo <= sum_v coef[:, v] x_(k, v) <= hi`` on the local variables of interval k."""

    def __init__(self) -> None:
        self.k: list[np.ndarray] = []
        self.coef: list[np.ndarray] = []
        self.lo: list[np.ndarray] = []
        self.hi: list[np.ndarray] = []
        self.code: list[np.ndarray] = []
        self.joint: list[np.ndarray] = []
        self.block: list[np.ndarray] = []
        self.labels: list[str] = []

    def add(self, k, coef, lo, hi, label: str, joints) -> None:
        k = np.asarray(k)
        shape = k.shape
        if label not in self.labels:
            self.labels.append(label)
        self.k.append(k.ravel())
        self.coef.append(np.asarray(coef, float).reshape(k.size, 4))
        self.lo.append(np.broadcast_to(np.asarray(lo, float), shape).ravel())
        self.hi.append(np.broadcast_to(np.asarray(hi, float), shape).ravel())
        self.code.append(np.full(k.size, self.labels.index(label)))
        self.joint.append(np.broadcast_to(np.asarray(joints, int), shape).ravel())
        self.block.append(np.full(k.size, len(self.block)))

    def stack(self):
        return (np.concatenate(self.k), np.concatenate(self.coef), np.concatenate(self.lo),
                np.concatenate(self.hi), RowLabels(self.labels, np.concatenate(self.code),
                                                   np.concatenate(self.joint),
                                                   np.concatenate(self.block)))


def _torque_affine(pts, alpha, ds, b_bar, names):
    """``(P, Q, offset)`` of tau = P a + Q b + offset at the points (the planner's expression)."""
    zero = np.zeros(pts.g.shape[1])
    r = torque_rows(pts, 0.0, ds, zero, alpha, names, b_bar)
    return r.P, r.Q, -r.hi


class RateSCP:
    """The SCP of the module docstring for one problem; re-used across its iterations."""

    #: what ``info["solver"]`` reports
    name = "highs"

    def __init__(self, problem: RateProblem) -> None:
        self.p = problem
        self.s = np.asarray(problem.s, float)
        self.ds = np.diff(self.s)
        self.N = self.ds.size
        if self.N < 4:
            raise ValueError(f"the torque-rate limit needs at least 4 grid intervals, got {self.N}")
        self.n = problem.effort.size
        self.W = {lam: point_weights(self.ds, lam) for lam in (0.0, 0.5, 1.0)}
        self._active: np.ndarray | None = None  # rows active at the last subproblem solution
        self.lp_log: list[tuple[int, int, float]] = []  # per LP: rows, simplex iterations, s
        self._layout: tuple[np.ndarray, ...] | None = None  # rows sorted by group, joint, k
        self.n_rows = 0  # rows of the full subproblem
        self._graded = self.ds < 0.75 * self.ds.max()  # the geometrically graded end intervals

    # -- constraint rows at a linearization point ------------------------------------------
    def _points(self, b_bar):
        """Coefficients, alpha and the viscous linearization b at lam = 0, 1/2, 1 per interval."""
        p = self.p
        N = self.N
        b_mid = 0.5 * (b_bar[:-1] + b_bar[1:])
        return {0.0: (_take(p.nodes, slice(0, N)), p.alpha_nodes[:N], b_bar[:N]),
                0.5: (p.mids, p.alpha_mids, np.maximum(b_mid, _B_FLOOR)),
                1.0: (_take(p.nodes, slice(1, N + 1)), p.alpha_nodes[1:], b_bar[1:])}

    def _local(self, b, a):
        """``(N, 4)`` local variables (b_k, a_k, b_(k+1), a_(k+1)) of node arrays b, a."""
        return np.stack([b[:-1], a[:-1], b[1:], a[1:]], axis=1)

    def _torque(self, b_bar):
        """Per lam: local coefficients ``(N, n, 4)`` and constants ``(N, n)`` of tau, twice (the
        torque rows' and the rate rows': the same expression, Coulomb included)."""
        out = {}
        names = self.p.joint_names
        for lam, (pts, alpha, bb) in self._points(b_bar).items():
            P, Q, off = _torque_affine(pts, alpha, self.ds, bb, names)
            wa, wb = self.W[lam]
            coef = P[:, :, None] * wa[:, None, :] + Q[:, :, None] * wb[:, None, :]
            out[lam] = (coef, off, off)
        p = self.p
        out["nodes"] = _torque_affine(p.nodes, p.alpha_nodes, np.append(self.ds, self.ds[-1]),
                                      np.maximum(b_bar, _B_FLOOR), names)
        return out

    def rows(self, b_bar: np.ndarray):
        """All rows linearized at ``b_bar`` (node sd^2, ``(N+1,)``)."""
        p, N, n, ds = self.p, self.N, self.n, self.ds
        R = _Rows()
        ks = np.arange(N)
        # consistency of b and a (equalities)
        eq = np.zeros((N, 4))
        eq[:, 0], eq[:, 1], eq[:, 2], eq[:, 3] = -1.0, -ds, 1.0, -ds
        eq[0] = (0.0, 0.0, 1.0, -1.5 * ds[0])
        eq[-1] = (1.0, 1.5 * ds[-1], 0.0, 0.0)
        R.add(ks, eq, 0.0, 0.0, "path velocity consistency", -1)
        tau = self._torque(b_bar)
        jj = np.broadcast_to(np.arange(n), (N, n))
        kk = np.broadcast_to(ks[:, None], (N, n))
        for lam, scale in ((0.0, 1.0 + p.tolerance), (0.5, 1.0)):
            coef, off, _ = tau[lam]
            sel = slice(1, None) if lam == 0.0 else slice(None)  # node 0 is constant
            R.add(kk[sel], coef[sel], -p.effort * scale - off[sel], p.effort * scale - off[sel],
                  "torque limit", jj[sel])
        if np.isfinite(p.acceleration).any():
            for lam, scale in ((0.0, 1.0 + p.tolerance), (0.5, 1.0)):
                pts = self._points(b_bar)[lam][0]
                r = acceleration_rows(pts, 0.0, ds, p.acceleration * scale, p.joint_names)
                keep = np.flatnonzero(np.isfinite(p.acceleration))
                wa, wb = self.W[lam]
                coef = r.P[:, :, None] * wa[:, None, :] + r.Q[:, :, None] * wb[:, None, :]
                sel = slice(1, None) if lam == 0.0 else slice(None)
                jk = np.broadcast_to(keep, (N, keep.size))
                R.add(np.broadcast_to(ks[:, None], jk.shape)[sel], coef[sel], r.lo[sel],
                      r.hi[sel], "acceleration limit", jk[sel])
        wa, wb = self.W[0.5]
        R.add(ks, wb, -np.inf, p.b_mid_max, "velocity limit", -1)
        self._rate_rows(R, tau, b_bar)
        out = R.stack()
        self.n_rows = out[0].size
        return out

    def _rate_terms(self, tau):
        """Two rate expressions per interval: local coefficients ``(N, n, 4)``, constants and
        the local index of the b they multiply."""
        N, ds = self.N, self.ds
        w = np.zeros((2, N, 3))  # weights on tau(0), tau(1/2), tau(1) of D (1/s... per unit s)
        w[0] = np.array([-3.0, 4.0, -1.0])[None, :] / ds[:, None]
        w[1] = np.array([1.0, -4.0, 3.0])[None, :] / ds[:, None]
        # the end intervals (constant jerk) are set by _end_rates
        bvar = np.zeros((2, N), int)
        bvar[1] = 2
        bvar[:, 0] = 2
        bvar[:, -1] = 0
        lams = (0.0, 0.5, 1.0)
        out = []
        for i in range(2):
            coef = sum(w[i, :, m, None, None] * tau[lam][0] for m, lam in enumerate(lams))
            const = sum(w[i, :, m, None] * tau[lam][2] for m, lam in enumerate(lams))
            out.append((coef, const, bvar[i]))
        self._end_rates(out, tau["nodes"])
        return out

    def _end_rates(self, out, nodes) -> None:
        """Exact end-interval rates (constant jerk): with u = t / h, tau = m a_1 u + O(u^3)
        gives ``D = m_0 a_1 / (3 ds)`` at rest; at the node side
        ``dtau/ds = m' a + m a' + c' b + 2 c a + r'`` with ``a' = +-a / (3 ds)`` and the
        coefficient derivatives by central differences on the grid."""
        P, Q, off = nodes
        N, ds = self.N, self.ds
        h = ds[0] + ds[1], ds[-1] + ds[-2]
        dP1, dQ1, dr1 = ((x[2] - x[0]) / h[0] for x in (P, Q, off))
        dPn, dQn, drn = ((x[N] - x[N - 2]) / h[1] for x in (P, Q, off))
        (c0, k0, _), (c1, k1, _) = out
        # first interval: row 0 at rest (u = 0), row 1 at node 1 (local b_1: 2, a_1: 3)
        c0[0] = 0.0
        k0[0] = 0.0
        c0[0][:, 3] = P[0] / (3.0 * ds[0])
        c1[0] = 0.0
        c1[0][:, 3] = dP1 + P[1] / (3.0 * ds[0]) + 2.0 * Q[1]
        c1[0][:, 2] = dQ1
        k1[0] = dr1
        # last interval: row 0 at node N-1 (local b: 0, a: 1), row 1 at rest
        c0[-1] = 0.0
        c0[-1][:, 1] = dPn - P[N - 1] / (3.0 * ds[-1]) + 2.0 * Q[N - 1]
        c0[-1][:, 0] = dQn
        k0[-1] = drn
        c1[-1] = 0.0
        k1[-1] = 0.0
        c1[-1][:, 1] = P[N] / (3.0 * ds[-1])

    def _rate_rows(self, R: _Rows, tau, b_bar) -> None:
        p, N = self.p, self.N
        limited = np.flatnonzero(np.isfinite(p.rate))
        if limited.size == 0:
            return
        ks = np.arange(N)
        for coef, const, bvar in self._rate_terms(tau):
            node = ks + bvar // 2
            bb = np.maximum(b_bar[node], _B_FLOOR)
            for sign in (1.0, -1.0):
                sc = sign * np.sqrt(bb)[:, None] / p.rate[None, limited]  # (N, m)
                c = sc[:, :, None] * coef[:, limited, :]
                c[np.arange(N), :, bvar] += (0.5 / bb)[:, None]
                hi = 1.5 - sc * const[:, limited]
                R.add(np.broadcast_to(ks[:, None], sc.shape), c, -np.inf, hi,
                      "torque rate limit", np.broadcast_to(limited, sc.shape))

    # -- exact check --------------------------------------------------------------------
    def violation(self, b: np.ndarray, a: np.ndarray):
        """Worst relative violation of the exact constraints at (b, a), with (what, joint, s).

        Rows are linearized at b itself, where the rate tangent is exact; the viscous
        linearization is exact there too.
        """
        k, coef, lo, hi, what = self.rows(np.maximum(b, _B_FLOOR))
        x = self._local(b, a)[k]
        val = np.einsum("rv,rv->r", coef, x)
        scale = np.maximum(np.where(np.isfinite(hi - lo), np.abs(hi - lo), 1.0), 1.0)
        eq = lo == hi
        scale = np.where(eq, 1.0, scale)
        with np.errstate(invalid="ignore"):
            v = np.maximum(lo - val, val - hi) / scale
        v = np.where(np.isnan(v), -np.inf, v)
        # the rate rows are scaled to 1.5 at the linearization point: relative to the limit
        r = int(np.argmax(v))
        return float(v[r]), what[r], float(0.5 * (self.s[k[r]] + self.s[k[r] + 1]))

    # -- QP --------------------------------------------------------------------------------
    def _objective(self, b: np.ndarray):
        """Duration model J(b) = sum of interval times, its gradient and Hessian (tridiagonal)."""
        ds, N = self.ds, self.N
        sq = np.sqrt(np.maximum(b, _B_FLOOR))
        J = 3.0 * ds[0] / sq[1] + 3.0 * ds[-1] / sq[N - 1]
        grad = np.zeros(N + 1)
        dia = np.zeros(N + 1)
        off = np.zeros(N)  # H[k, k+1]
        grad[1] += -1.5 * ds[0] / sq[1] ** 3
        dia[1] += 2.25 * ds[0] / sq[1] ** 5
        grad[N - 1] += -1.5 * ds[-1] / sq[N - 1] ** 3
        dia[N - 1] += 2.25 * ds[-1] / sq[N - 1] ** 5
        k = np.arange(1, N - 1)
        x, y = sq[k], sq[k + 1]
        u = x + y
        J += float(np.sum(2.0 * ds[k] / u))
        grad[k] += -ds[k] / (u * u * x)
        grad[k + 1] += -ds[k] / (u * u * y)
        dia[k] += ds[k] * (1.0 / (u ** 3 * x * x) + 0.5 / (u * u * x ** 3))
        dia[k + 1] += ds[k] * (1.0 / (u ** 3 * y * y) + 0.5 / (u * u * y ** 3))
        off[k] += ds[k] / (u ** 3 * x * y)
        return float(J), grad, dia, off

    def _assemble(self, k, coef):
        """Sparse A (rows x 2(N-1)) from local rows; columns 2(j-1) (b_j) and 2(j-1)+1 (a_j)."""
        N = self.N
        v = np.arange(4)
        node = k[:, None] + v[None, :] // 2
        col = 2 * (node - 1) + v[None, :] % 2
        ok = (node >= 1) & (node <= N - 1)
        ok = np.broadcast_to(ok, coef.shape)
        rows = np.broadcast_to(np.arange(k.size)[:, None], coef.shape)
        return (rows[ok].astype(np.int64), col[ok].astype(np.int64), coef[ok])

    @staticmethod
    def _scaled_excess(val, lo, hi):
        """Per row ``max(lo - val, val - hi)`` relative to the row's range (>= 1): > 0 violated,
        close to 0 active, the same measure as :meth:`violation`."""
        scale = np.maximum(np.where(np.isfinite(hi - lo), np.abs(hi - lo), 1.0), 1.0)
        with np.errstate(invalid="ignore"):
            v = np.maximum(lo - val, val - hi) / scale
        return np.where(np.isnan(v), -np.inf, v)

    def _values(self, k, coef, b, a):
        """Row values at node arrays (b, a)."""
        return np.einsum("rv,rv->r", coef, self._local(b, a)[k])

    def _lp(self, k, coef, lo, hi, b_bar, weights):
        """HiGHS (``casadi.conic``) on the given rows: minimize ``weights . b``. ``(b, a)`` node
        arrays, or None when the LP is infeasible or fails."""
        N = self.N
        nv = 2 * (N - 1)
        bi = 2 * (np.arange(1, N) - 1)
        # columns scaled so that every variable is O(1): b by b_bar, a by b_bar / ds
        sc = np.ones(nv)
        sc[bi] = np.maximum(b_bar[1:N], _B_FLOOR)
        sc[bi + 1] = sc[bi] / np.maximum(self.ds[1:], self.ds[:-1])
        ri, ci, vi = self._assemble(k, coef)
        order = np.lexsort((ri, ci))  # compressed-column order for the casadi sparsity
        ri, ci, vi = ri[order], ci[order], vi[order] * sc[ci[order]]
        colind = np.concatenate([[0], np.cumsum(np.bincount(ci, minlength=nv))])
        sp = ca.Sparsity(k.size, nv, colind.tolist(), ri.tolist())
        g = np.zeros(nv)
        g[bi] = weights[1:N]
        lbx = np.full(nv, -np.inf)
        ubx = np.full(nv, np.inf)
        lbx[bi] = 0.0
        ubx[bi] = self.p.b_max[1:N]
        solver = ca.conic("torque_rate_lp", "highs", {"h": ca.Sparsity(nv, nv), "a": sp},
                          {"highs": {"output_flag": False}, "error_on_fail": False})
        try:
            sol = solver(g=g * sc, a=ca.DM(sp, vi), lba=lo, uba=hi, lbx=lbx / sc, ubx=ubx / sc)
        except RuntimeError:
            return None
        stats = solver.stats()
        self.lp_log.append((k.size, int(stats.get("simplex_iteration_count", -1)),
                            float(stats.get("t_wall_solver", float("nan")))))
        if not stats.get("success", False):
            return None
        w = np.array(sol["x"]).ravel() * sc
        b = np.zeros(N + 1)
        a = np.zeros(N + 1)
        b[1:N] = np.maximum(w[0::2], 0.0)
        a[1:N] = w[1::2]
        return b, a

    def _neighbours(self, k, what: RowLabels, rows: np.ndarray, spread: int) -> np.ndarray:
        """Indices of the rows of the same group and joint as ``rows`` in the intervals
        k - spread .. k + spread. The row layout does not depend on the linearization point, so
        the sorted layout is computed once."""
        if self._layout is None:
            order = np.lexsort((k, what.joint, what.block))
            key = what.block[order] * (self.n + 1) + what.joint[order]
            first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
            group = np.cumsum(np.r_[True, key[1:] != key[:-1]]) - 1
            last = np.r_[first[1:], key.size] - 1
            pos = np.empty(k.size, int)
            pos[order] = np.arange(k.size)
            self._layout = (order, pos, first[group[pos]], last[group[pos]])
        order, pos, first, last = self._layout
        lo = np.maximum(pos[rows] - spread, first[rows])
        hi = np.minimum(pos[rows] + spread, last[rows])
        mark = np.zeros(k.size + 1, int)
        np.add.at(mark, lo, 1)
        np.add.at(mark, hi + 1, -1)
        return order[np.cumsum(mark[:-1]) > 0]

    def solve_lp(self, b_bar: np.ndarray, weights: np.ndarray,
                 near: tuple[np.ndarray, np.ndarray] | None = None):
        """One subproblem: rows linearized at ``b_bar``, minimize ``weights . b`` (the gradient
        of the duration at the current iterate). Returns ``(b, a)`` node arrays or None when the
        LP is infeasible or fails.

        Solved by row generation: the LP over a working set (the equalities, the rows active at
        the previous subproblem's solution, and those within ``WORK_MARGIN`` of active at
        ``near``, the current iterate), then adds every row the solution violates (and the rows
        within ``ADD_MARGIN`` of active) and solves again, until the solution meets all rows: it
        then solves the full LP (a relaxation whose optimum is feasible is optimal). An
        infeasible working-set LP means
        the full LP is infeasible too (fewer rows).
        """
        k, coef, lo, hi, what = self.rows(b_bar)
        work = lo == hi
        if self._active is not None:
            work |= self._active
        else:  # first subproblem: from rest the rate limit binds along the graded end intervals
            work |= what.is_("torque rate limit") & self._graded[k]
        if near is not None:
            work |= self._scaled_excess(self._values(k, coef, *near), lo, hi) > -WORK_MARGIN
        for r in range(MAX_ROUNDS):
            out = self._lp(k[work], coef[work], lo[work], hi[work], b_bar, weights)
            if out is None:
                return None
            v = self._scaled_excess(self._values(k, coef, *out), lo, hi)
            missing = (v > ROW_TOLERANCE) & ~work
            if not missing.any():
                self._active = v > -ADD_MARGIN
                return out
            work |= v > -ADD_MARGIN
            work[self._neighbours(k, what, np.flatnonzero(missing), SPREAD << r)] = True
        return self._lp(k, coef, lo, hi, b_bar, weights)


def solve_torque_rate(problem: RateProblem, b_start: np.ndarray, max_iterations: int = 50,
                      tolerance: float = 1e-6, scp_type: type[RateSCP] = RateSCP) -> RateResult:
    """SCP of the module docstring from the reachability profile ``b_start`` (``(N+1,)``);
    ``scp_type``: how the subproblems are solved (a :class:`RateSCP`)."""
    t0 = time.perf_counter()
    scp = scp_type(problem)
    b_bar = np.maximum(np.asarray(b_start, float), 0.0)
    durations: list[float] = []
    b = a = None
    converged = False
    it = 0
    for _ in range(7):  # first subproblem: shrink the linearization point until feasible
        it += 1
        bb = np.maximum(b_bar, _B_FLOOR)
        a_guess = 0.5 * np.gradient(b_bar, scp.s)  # sdd = (d sd^2 / ds) / 2
        a_guess[[0, -1]] = 0.0
        out = scp.solve_lp(bb, scp._objective(bb)[1], near=(b_bar, a_guess))
        if out is not None and np.all(out[0][1:-1] > 0):
            b, a = out
            break
        b_bar = b_bar / 4.0
    if b is None:
        worst, (what, j), s_at = scp.violation(np.maximum(b_start, _B_FLOOR),
                                               np.zeros_like(b_start))
        joint = f" of joint '{problem.joint_names[j]}'" if j >= 0 else ""
        return RateResult(False, message=f"no feasible torque-rate-limited profile: {what}"
                          f"{joint} at s={s_at:.4f} cannot be met", failed_s=s_at,
                          iterations=it, info={"solve_s": time.perf_counter() - t0,
                                               "lp_rows": [x[0] for x in scp.lp_log]})
    J, grad, _, _ = scp._objective(b)
    durations.append(J)
    for _ in range(max_iterations - 1):
        it += 1
        out = scp.solve_lp(b, grad, near=(b, a))
        if out is None:
            break  # keep the last (feasible) iterate
        nb, na = out
        step = 1.0
        slope = float(grad @ (nb - b))
        while step > 1e-4:
            cb = b + step * (nb - b)
            if np.all(cb[1:-1] > 0):
                Jc = scp._objective(cb)[0]
                if Jc <= J + 1e-4 * step * slope:
                    break
            step *= 0.5
        else:
            converged = True  # no descent along the segment: stationary
            break
        b, a = cb, a + step * (na - a)
        Jn, grad, _, _ = scp._objective(b)
        durations.append(Jn)
        change = abs(J - Jn) / Jn
        J = Jn
        if change <= tolerance:
            converged = True
            break
    worst, (what, j), s_at = scp.violation(b, a)
    info = {"solve_s": time.perf_counter() - t0, "max_violation": worst, "solver": scp.name,
            "lp_rows": [x[0] for x in scp.lp_log],
            "lp_simplex_iterations": [x[1] for x in scp.lp_log],
            "lp_solver_s": [x[2] for x in scp.lp_log], "rows": scp.n_rows}
    if worst > 1e-6:
        joint = f" of joint '{problem.joint_names[j]}'" if j >= 0 else ""
        return RateResult(False, message=f"torque-rate SCP result violates the {what}{joint} "
                          f"at s={s_at:.4f} by {worst:.2e} (relative)", failed_s=s_at,
                          iterations=it, durations=durations, info=info)
    return RateResult(True, b, a, "solved", iterations=it, durations=durations,
                      converged=converged, info=info)
