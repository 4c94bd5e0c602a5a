"""Regularized model correction alpha on the path grid (Steinhauser and Swevers 2017).

Per joint, with the torque mismatch ``dtau`` (measured minus nominal model torque) resampled onto
the M points of the path grid, the new correction is

    alpha = argmin ||dtau - alpha||^2 + g1 ||alpha||^2 + g2 ||alpha - alpha_prev||^2
                   + g3 ||D alpha||^2,

``D`` the ``(M-1, M)`` first-difference matrix (``(D a)_k = a_(k+1) - a_k``, per grid step, not
divided by the step length). Setting the gradient to zero gives the linear system

    [(1 + g1 + g2) I + g3 D'D] alpha = dtau + g2 alpha_prev,

whose matrix is symmetric positive definite and tridiagonal: all joints are solved at once (one
right-hand side per joint) in O(M) with ``scipy.linalg.solve_banded``.

**Squared norms instead of the paper's plain norms.** The paper writes the objective with
(unsquared) 2-norms / 1-norms. Those terms are not differentiable at zero, which makes the
minimizer sparse or piecewise constant (alpha exactly zero, or exactly equal to the previous
iterate, or flat between kinks) and requires a conic (SOCP) solver in every iteration. Squaring
every term keeps the same trade-offs, gives a unique closed-form solution that is linear in
``dtau`` and ``alpha_prev`` (so its behaviour can be analysed and tested exactly), and costs one
banded solve. The price: small deviations are shrunk proportionally instead of being set exactly
to zero. The plain-norm problem as written is :mod:`ilc_learner.correction_socp`
(``learner.objective: paper``).

**What each weight does** (all dimensionless, >= 0; ``g1 = g2 = g3 = 0`` gives ``alpha = dtau``):

- ``g1`` shrinks alpha toward zero (trust in the nominal model): a constant mismatch ``c`` gives
  ``alpha = c / (1 + g1 + g2)``, and repeated learning with ``alpha_prev`` converges to
  ``c / (1 + g1)``, a permanent bias unless ``g1 = 0``.
- ``g2`` ties alpha to the previous iteration's correction (slows learning, filters the run-to-run
  noise): alpha is the weighted mean ``(dtau + g2 alpha_prev) / (1 + g2)`` for ``g1 = g3 = 0``,
  always between the two.
- ``g3`` smooths alpha along the path: it penalizes differences between neighbouring grid points,
  a low-pass in s whose length is about ``sqrt(g3 / (1 + g1 + g2))`` grid points. A constant
  mismatch is not affected (``D c = 0``). At the path ends the solution has zero slope (natural
  boundary), so a mismatch still sloped there is flattened over the smoothing length. Because D
  is per grid step, keep the smoothing length in s when changing the grid size M by scaling g3
  with ``(M_new / M_old)^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded


@dataclass(frozen=True)
class CorrectionWeights:
    """Weights of the correction problem (dimensionless, finite, >= 0).

    Attributes:
        g1: shrinkage toward zero (||alpha||^2).
        g2: tie to the previous correction (||alpha - alpha_prev||^2).
        g3: smoothness along the path (||D alpha||^2, D = first difference per grid step).
    """

    g1: float = 0.0
    g2: float = 0.0
    g3: float = 0.0

    def __post_init__(self) -> None:
        for name in ("g1", "g2", "g3"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ValueError(f"correction weight {name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"correction weight {name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, float(value))


def _check_array(x: np.ndarray, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if shape is None:
        if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
            raise ValueError(f"{name} must have shape (M, n) with M, n >= 1, got {x.shape}")
    elif x.shape != shape:
        raise ValueError(f"{name} has shape {x.shape}, expected {shape} (same grid and joints "
                         "as dtau)")
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        k, j = bad[0]
        raise ValueError(f"{name} at grid point {k} joint {j} is not finite ({x[k, j]})")
    return x


def check_correction_inputs(dtau: np.ndarray, alpha_prev: np.ndarray | None
                            ) -> tuple[np.ndarray, np.ndarray]:
    """``(dtau, alpha_prev)`` as float ``(M, n)`` arrays (``alpha_prev`` None -> zeros).

    Raises:
        ValueError: bad shapes or non-finite values (naming grid point and joint).
    """
    d = _check_array(dtau, "dtau")
    if alpha_prev is None:
        return d, np.zeros_like(d)
    return d, _check_array(alpha_prev, "alpha_prev", d.shape)


def correction_matrix_bands(m: int, weights: CorrectionWeights) -> np.ndarray:
    """``(3, m)`` banded storage (``solve_banded`` layout) of ``(1 + g1 + g2) I + g3 D'D``."""
    diag = np.full(m, 1.0 + weights.g1 + weights.g2)
    if m > 1:
        dtd = np.full(m, 2.0)
        dtd[0] = dtd[-1] = 1.0
        diag += weights.g3 * dtd
    ab = np.zeros((3, m))
    ab[1] = diag
    ab[0, 1:] = -weights.g3
    ab[2, :-1] = -weights.g3
    return ab


def solve_correction(dtau: np.ndarray, alpha_prev: np.ndarray | None,
                     weights: CorrectionWeights) -> np.ndarray:
    """New correction alpha (``(M, n)``, N m) from the mismatch ``dtau`` on the path grid.

    Args:
        dtau: torque mismatch on the grid, ``(M, n)`` N m.
        alpha_prev: previous correction on the same grid, ``(M, n)`` N m, or None (treated as 0).
        weights: :class:`CorrectionWeights`.

    Raises:
        ValueError: bad shapes or non-finite values (naming grid point and joint).
    """
    if not isinstance(weights, CorrectionWeights):
        raise TypeError(f"weights must be CorrectionWeights, got {type(weights).__name__}")
    d, prev = check_correction_inputs(dtau, alpha_prev)
    rhs = d + weights.g2 * prev
    ab = correction_matrix_bands(d.shape[0], weights)
    return solve_banded((1, 1), ab, rhs, check_finite=False)
