"""The paper's correction problem as written (eq. 7, plain 2-norms): a second-order cone program.

Per joint, with the torque mismatch ``d = dtau_j`` and the previous correction ``p = alpha_prev_j``
on the M points of the path grid (N m), the new correction is

    alpha_j = argmin ||d - a|| + g1 ||a|| + g2 ||a - p|| + g3 ||D a||,

every norm the Euclidean norm over the M samples of that joint (``D a`` over its M - 1 first
differences per grid step, as in :mod:`ilc_learner.correction`). Each norm goes into an
epigraph variable and a second-order cone ``Q^k = {(t, r): ||r|| <= t}``:

    min  t0 + g1 t1 + g2 t2 + g3 t3
    s.t. (t0, d - a) in Q^(M+1),  (t1, a) in Q^(M+1),  (t2, a - p) in Q^(M+1),  (t3, D a) in Q^M

(a term with a zero weight is left out). The objective of all joints is the sum of the per-joint
objectives, so the joints do not interact; they are solved as one block-diagonal SOCP (one
interior-point solve, cheaper than n separate ones) with Clarabel. See ``docs/objective.md`` for
why the norms run per joint and how the solution differs from the squared form.

**Scale-free.** The problem of one joint is positively homogeneous: scaling ``d`` and ``p`` by c
scales the minimizer by c. Each joint's data are divided by their largest magnitude before the
solve and the solution multiplied back, so the solver's tolerances are relative per joint and the
weights mean the same for a 150 N m shoulder and a 5 N m wrist.

**Failures** come back as :class:`CorrectionSolveError` (a ``ValueError``, like the learner's
other refusals) naming the joint: after a failed joint solve every joint is solved alone to find
which one fails. A joint that fails alone is solved once more with the tolerances
:data:`RELAXED` times looser before it is refused: when the optimum is alpha = 0 (the apex of the
cones, e.g. a wrist whose mismatch the identification already explains, with a previous alpha of
~1e-9 of its data), Clarabel can stall at 1e-10 (``InsufficientProgress``) and converge at 1e-8.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import clarabel
import numpy as np
from scipy.sparse import csc_matrix

from ilc_learner.correction import CorrectionWeights, check_correction_inputs

#: Solver statuses accepted as a solution (``AlmostSolved``: met Clarabel's reduced tolerances).
ACCEPTED = ("Solved", "AlmostSolved")
#: Factor on the tolerances of the second solve of a joint that failed alone.
RELAXED = 100.0


class CorrectionSolveError(ValueError):
    """The conic solver found no solution for a joint; the message names the joint."""


@dataclass(frozen=True)
class _Term:
    weight: float
    kind: str  # "fit" (d - a), "size" (a), "change" (a - p), "smooth" (D a)


def _terms(weights: CorrectionWeights, m: int) -> tuple[_Term, ...]:
    """The norm terms with a positive weight (no smoothness term on a 1-point grid)."""
    terms = [_Term(1.0, "fit"), _Term(weights.g1, "size"), _Term(weights.g2, "change"),
             _Term(weights.g3 if m > 1 else 0.0, "smooth")]
    return tuple(t for t in terms if t.weight > 0)


def paper_objective(alpha: np.ndarray, dtau: np.ndarray, alpha_prev: np.ndarray | None,
                    weights: CorrectionWeights) -> np.ndarray:
    """Eq. 7's objective per joint ``(n,)`` (N m) of ``alpha`` (``(M, n)``)."""
    a = np.asarray(alpha, float)
    p = np.zeros_like(a) if alpha_prev is None else np.asarray(alpha_prev, float)
    return (np.linalg.norm(dtau - a, axis=0) + weights.g1 * np.linalg.norm(a, axis=0)
            + weights.g2 * np.linalg.norm(a - p, axis=0)
            + weights.g3 * np.linalg.norm(np.diff(a, axis=0), axis=0))


class _Problem:
    """The constant part (A, q, cones) of the block-diagonal SOCP for n joints of M samples and
    the Clarabel solver built on it; each solve only updates ``b`` (the data)."""

    def __init__(self, m: int, n: int, weights: CorrectionWeights,
                 settings: clarabel.DefaultSettings) -> None:
        self.m, self.n = m, n
        self.terms = _terms(weights, m)
        nt = len(self.terms)
        nv = n * m + n * nt
        q = np.zeros(nv)
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        vals: list[np.ndarray] = []
        cones = []
        self.data_rows: list[tuple[int, str, int]] = []  # (row offset, kind, joint)
        r = 0
        k = np.arange(m)
        for j in range(n):
            a0 = j * m
            for i, term in enumerate(self.terms):
                t_col = n * m + j * nt + i
                q[t_col] = term.weight
                rows.append(np.array([r]))
                cols.append(np.array([t_col]))
                vals.append(np.array([-1.0]))  # s_0 = t
                if term.kind == "smooth":  # s = -D a (its norm is ||D a||)
                    kk = np.arange(m - 1)
                    rows += [r + 1 + kk, r + 1 + kk]
                    cols += [a0 + kk, a0 + kk + 1]
                    vals += [-np.ones(m - 1), np.ones(m - 1)]
                    size = m - 1
                else:  # s = c - a with c = d, 0 or p
                    rows.append(r + 1 + k)
                    cols.append(a0 + k)
                    vals.append(np.ones(m))
                    size = m
                    if term.kind != "size":
                        self.data_rows.append((r + 1, term.kind, j))
                cones.append(clarabel.SecondOrderConeT(size + 1))
                r += size + 1
        self.rows = r
        a_mat = csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(r, nv))
        p_mat = csc_matrix((nv, nv))
        self.q = q
        self.solver = clarabel.DefaultSolver(p_mat, q, a_mat, np.zeros(r), cones, settings)

    def solve(self, d: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, str]:
        """Minimizers ``(M, n)`` for scaled data ``d``, ``p`` (``(M, n)``) and the status."""
        b = np.zeros(self.rows)
        for r, kind, j in self.data_rows:
            b[r:r + self.m] = d[:, j] if kind == "fit" else p[:, j]
        self.solver.update(b=b)
        sol = self.solver.solve()
        x = np.asarray(sol.x)[: self.n * self.m]
        return x.reshape(self.n, self.m).T, str(sol.status)


class PaperCorrectionSolver:
    """Solves eq. 7 (plain norms) for all joints; keeps the solver between calls of one shape.

    Args:
        weights: :class:`CorrectionWeights` (the same g1, g2, g3 as the squared form, but the
            terms are norms, not squared norms: see ``docs/objective.md``).
        tolerance: Clarabel's relative and absolute gap and feasibility tolerance on the
            per-joint scaled problem (data of magnitude 1).
        max_iterations: interior-point iteration limit per solve.
    """

    def __init__(self, weights: CorrectionWeights, *, tolerance: float = 1e-10,
                 max_iterations: int = 100) -> None:
        if not isinstance(weights, CorrectionWeights):
            raise TypeError(f"weights must be CorrectionWeights, got {type(weights).__name__}")
        if not (np.isfinite(tolerance) and 0 < tolerance < 1e-2):
            raise ValueError(f"tolerance must be in (0, 0.01), got {tolerance}")
        if int(max_iterations) < 1:
            raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
        self.weights = weights
        self.settings = self._settings(tolerance, max_iterations)
        self.relaxed_settings = self._settings(min(tolerance * RELAXED, 1e-3), max_iterations)
        self._problems: dict[tuple[int, int, bool], _Problem] = {}

    @staticmethod
    def _settings(tolerance: float, max_iterations: int) -> clarabel.DefaultSettings:
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # keeps the data updatable between solves
        settings.max_iter = int(max_iterations)
        for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
            setattr(settings, name, float(tolerance))
        return settings

    def _problem(self, m: int, n: int, relaxed: bool = False) -> _Problem:
        key = (m, n, relaxed)
        if key not in self._problems:
            settings = self.relaxed_settings if relaxed else self.settings
            self._problems[key] = _Problem(m, n, self.weights, settings)
        return self._problems[key]

    def solve(self, dtau: np.ndarray, alpha_prev: np.ndarray | None,
              joint_names: Sequence[str] | None = None) -> np.ndarray:
        """New correction alpha (``(M, n)``, N m) minimizing eq. 7 per joint.

        Args:
            dtau: torque mismatch on the grid, ``(M, n)`` N m.
            alpha_prev: previous correction on the same grid, ``(M, n)`` N m, or None (0).
            joint_names: names for error messages (default ``joint <index>``).

        Raises:
            ValueError: bad shapes or non-finite values (naming grid point and joint).
            CorrectionSolveError: the solver failed on a joint (naming it and the status).
        """
        d, p = check_correction_inputs(dtau, alpha_prev)
        m, n = d.shape
        names = list(joint_names) if joint_names is not None else [f"joint {j}" for j in
                                                                    range(n)]
        if len(names) != n:
            raise ValueError(f"{len(names)} joint names for {n} joints of dtau")
        scale = np.maximum(np.abs(d).max(axis=0), np.abs(p).max(axis=0))
        scale[scale == 0] = 1.0  # all-zero data: the minimizer is 0 and scaling is irrelevant
        ds, ps = d / scale, p / scale
        x, status = self._problem(m, n).solve(ds, ps)
        if status not in ACCEPTED:
            cols = []
            single = self._problem(m, 1)
            for j in range(n):
                xj, sj = single.solve(ds[:, j:j + 1], ps[:, j:j + 1])
                if sj not in ACCEPTED:
                    xj, sj = self._problem(m, 1, True).solve(ds[:, j:j + 1], ps[:, j:j + 1])
                if sj not in ACCEPTED:
                    raise CorrectionSolveError(
                        f"eq. 7 correction for joint '{names[j]}' not solved: conic solver "
                        f"status {sj} (max |dtau| {scale[j]:.4g} N m, M = {m})")
                cols.append(xj[:, 0])
            x = np.column_stack(cols)
        return x * scale
