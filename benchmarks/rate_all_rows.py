"""The torque-rate SCP with every row in every LP: the reference the row generation of
:class:`topt_planner.torque_rate.RateSCP` is compared with (``benchmarks/torque_rate.py``, the
planner's tests)."""

from __future__ import annotations

import numpy as np
from topt_planner.planner import TimeOptimalPlanner
from topt_planner.torque_rate import RateSCP


class AllRowsSCP(RateSCP):
    """Each subproblem is the LP over all rows (HiGHS through ``casadi.conic``)."""

    name = "highs_full"

    def solve_lp(self, b_bar: np.ndarray, weights: np.ndarray,
                 near: tuple[np.ndarray, np.ndarray] | None = None):
        k, coef, lo, hi, _ = self.rows(b_bar)
        return self._lp(k, coef, lo, hi, b_bar, weights)


class AllRowsPlanner(TimeOptimalPlanner):
    """:class:`TimeOptimalPlanner` whose torque-rate stage solves every LP with all rows."""

    rate_scp = AllRowsSCP
