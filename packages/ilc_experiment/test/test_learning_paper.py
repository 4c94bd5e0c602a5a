"""The paper objective (eq. 7, plain norms) on the default scenario: the shipped
``ur5e_payload_paper`` differs from ``ur5e_payload`` only in its name and learner weights, and
meets issue 3's learning bar (issue 16's goal)."""

from __future__ import annotations

import numpy as np
from ilc_experiment.convergence import first_iteration_at_bar
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.scenario import load_scenario


def test_paper_scenario_is_the_default_but_for_the_learner():
    paper, default = load_scenario("ur5e_payload_paper"), load_scenario(None)
    assert paper.params["learner.objective"] == "paper"
    differ = {k for k in paper.params.keys() | default.params.keys()
              if paper.params.get(k) != default.params.get(k)}
    assert differ == {"scenario.name", "learner.mode", "learner.objective", "learner.gamma2"}, \
        differ


def test_paper_objective_reaches_the_bar_on_the_default_scenario():
    sc = load_scenario("ur5e_payload_paper")  # its start tolerance is the default scenario's
    res = run_offline(sc, 10)
    recs = res.summary.iterations
    assert recs[0].max_torque_ratio > 1.0 and recs[0].saturated_fraction > 0.0
    hit = first_iteration_at_bar(recs, res.summary.oracle.duration_s)
    assert hit is not None and hit <= 4, [(r.iteration, r.max_torque_ratio,
                                           r.rms_tracking_error_rad, r.duration_s) for r in recs]
    # measured: iteration 3 (the squared form on ur5e_payload: 4); and it stays there
    for r in recs[hit:]:
        assert r.max_torque_ratio <= 1.0
        assert abs(r.duration_s / res.summary.oracle.duration_s - 1.0) <= 0.02
    # the norm on the change switches learning off joint by joint once a change is not worth
    # its cost: some joint's alpha stops exactly (measured: joints 1 and 4 at iteration 9, RMS
    # change 0 N m; the squared form's changes only shrink geometrically, 0.01-0.26 N m there)
    change = [np.sqrt(np.mean((res.runs[i].correction.alpha - res.runs[i - 1].correction.alpha)
                              ** 2, axis=0)) for i in range(hit + 1, 10)]
    assert min(c.min() for c in change) < 1e-6, change
