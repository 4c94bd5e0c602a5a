"""The check of an array of joint values (one row per sample or point, one column per joint):
the problem an error message names."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


def joint_array_problem(arr: np.ndarray, rows: int, joint_names: Sequence[str],
                        row: Callable[[int], str]) -> str | None:
    """What is wrong with ``arr`` as ``rows`` rows of one value per joint of ``joint_names``:
    its shape, or its first (row-major) entry that is NaN or infinite, ``row(i)`` naming row i
    (e.g. ``"point 3"``); None if nothing is."""
    n = len(joint_names)
    if arr.shape != (rows, n):
        return f"has shape {arr.shape}, expected ({rows}, {n}) for joints {list(joint_names)}"
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = (int(x) for x in bad[0])
        return f"of {row(i)} joint '{joint_names[j]}' is not finite ({arr[i, j]})"
    return None
