"""Where an array stops being finite: the index a check names in its error message."""

from __future__ import annotations

import numpy as np


def first_non_finite(arr: np.ndarray) -> tuple[int, ...] | None:
    """The index of the first (row-major) entry of ``arr`` that is NaN or infinite; None if
    every entry is finite."""
    bad = np.argwhere(~np.isfinite(arr))
    return tuple(int(i) for i in bad[0]) if bad.size else None
