"""One case of a sweep: an offline learning experiment, as rows of the table (pure, no Ray).

:func:`run_case` builds the case's scenario (the scenario file, the variant's parameters, the
case's waypoints and ``learner.mode``), runs the learning loop of ``ilc_experiment`` and returns
one row per iteration. In transfer mode it starts from the spec's robot model files, or first
learns one on the case's learning paths (hybrid runs chained through the model,
:func:`learn_model`), cached in ``cache_dir`` by the hash of what it learned from (the same
model for every case that shares those paths).

Row fields (the table's columns, units as in ``summary.json``): ``case_id``, ``iteration``,
``duration_s``, ``oracle_duration_s`` (T*), ``duration_error`` (T/T* - 1), ``max_torque_ratio``,
``saturated_fraction``, ``rms_tracking_error_rad``, ``max_tracking_error_rad``, ``dtau_norm``,
``alpha_norm`` (N m), ``payload_mass_id_kg`` (hybrid/transfer; NaN otherwise), ``stop_reason``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from ilc_experiment.learning_loop import run_offline
from ilc_experiment.robot_model_file import (
    RobotModelFile,
    from_dict,
    load,
    model_after,
    start_with,
    to_dict,
)
from ilc_experiment.scenario import Scenario, check_parameter_names, load_scenario
from robot_path.params import path_from_params, robot_from_params

from ilc_sweep.spec import Case

FIGURES = ("duration_s", "max_torque_ratio", "saturated_fraction", "rms_tracking_error_rad",
           "max_tracking_error_rad", "dtau_norm", "alpha_norm")


def case_scenario(case: Case, waypoints: list[list[float]] | np.ndarray, mode: str,
                  margin: float = 0.0, base: Scenario | None = None) -> Scenario:
    """The scenario of ``case`` on ``waypoints`` (rad) in learner ``mode`` (alpha/hybrid)."""
    base = base or load_scenario(case.scenario)
    params = dict(base.params)
    params.update(case.params)
    params["path.waypoints"] = [float(x) for x in np.ravel(waypoints)]
    params["learner.mode"] = mode
    params["planner.model_margin"] = float(margin)
    check_parameter_names(params, f"{case.scenario} variant '{case.variant}'")
    robot = (robot_from_params(params) if any(k.startswith("robot.") for k in case.params)
             else base.robot)
    return Scenario(base.file, params, robot, path_from_params(params, robot))


def learn_model(case: Case, cache_dir: Path | None = None, base: Scenario | None = None
                ) -> RobotModelFile:
    """The robot model learned on ``case.learn_paths`` (hybrid, ``learn_iterations`` runs each,
    every path starting from the model of the ones before); cached in ``cache_dir``."""
    assert case.transfer is not None
    key = hashlib.sha256(json.dumps([case.scenario, case.params, case.learn_paths,
                                     case.transfer.learn_iterations], sort_keys=True
                                    ).encode()).hexdigest()[:16]
    cached = None if cache_dir is None else Path(cache_dir) / f"model_{key}.json"
    if cached is not None and cached.is_file():
        return from_dict(json.loads(cached.read_text()), str(cached))
    model = None
    for wp in case.learn_paths:
        sc = case_scenario(case, wp, "hybrid", base=base)
        start = None if model is None else start_with(model, sc)
        res = run_offline(sc, case.transfer.learn_iterations, with_oracle=False,
                          identification=None if start is None else start.identification)
        model = model_after(sc, res, model) or model
    if model is None:
        raise RuntimeError("the learning paths identified nothing")
    if cached is not None:
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(to_dict(model)))
        tmp.replace(cached)
    return model


def _float(x: Any) -> float:
    return float("nan") if x is None else float(x)


def run_case(case: Case, cache_dir: Path | None = None) -> list[dict[str, Any]]:
    """Rows of ``case`` (one per iteration run); raises whatever the experiment raises."""
    base = load_scenario(case.scenario)
    start = None
    if case.mode == "transfer":
        model = (load(list(case.transfer.model_from)) if case.transfer.model_from
                 else learn_model(case, cache_dir, base))
        sc = case_scenario(case, case.waypoints, "hybrid", case.transfer.model_margin, base)
        start = start_with(model, sc)
    else:
        sc = case_scenario(case, case.waypoints, case.mode, base=base)
    res = run_offline(sc, case.iterations,
                      identification=None if start is None else start.identification,
                      margin=None if start is None else start.margin)
    summary = res.summary
    t_star = _float(summary.oracle.duration_s) if summary.oracle else float("nan")
    rows = []
    for rec in summary.iterations:
        row: dict[str, Any] = {"case_id": case.case_id, "iteration": rec.iteration}
        row.update({k: _float(getattr(rec, k)) for k in FIGURES})
        row["oracle_duration_s"] = t_star
        row["duration_error"] = (rec.duration_s / t_star - 1.0
                                 if math.isfinite(t_star) and t_star > 0 else float("nan"))
        row["payload_mass_id_kg"] = _float(rec.identified.get("payload_mass_kg"))
        row["stop_reason"] = summary.stop_reason
        rows.append(row)
    if not rows:
        raise RuntimeError(f"no iteration ran: {summary.stop_reason}")
    return rows

