"""The sweep's table: one Parquet row per case and iteration (a failed case: one row, its
error), with the case's spec and the software versions; and the placement record.

``DIR/cases/<case_id>.parquet`` holds each finished case (written once, by the driver, when the
case's task returns: a task that Ray ran twice after losing a node still gives one file), and
``DIR/results.parquet`` all of them in the spec's case order. Only deterministic columns go
there (the same spec and seed give the same table); where and how long each case ran goes to
``DIR/placement.parquet`` (``case_id``, ``node_id``, ``node``: the node's custom resource
names, ``pid``, ``wall_s``).
"""

from __future__ import annotations

import json
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ilc_sweep.spec import Case

RESULTS = "results.parquet"
PLACEMENT = "placement.parquet"
CASES_DIR = "cases"
VERSION_PACKAGES = ("robot_path", "topt_planner", "robot_sim", "ilc_learner", "ilc_experiment",
                    "ilc_sweep", "numpy", "scipy", "mujoco", "pin", "casadi", "ray", "pyarrow")


def versions() -> dict[str, str]:
    """Python and package versions (``?``: not installed)."""
    out = {"python": platform.python_version()}
    for p in VERSION_PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = "?"
    return out


def case_columns(case: Case, sweep: str, spec_json: str, versions_json: str
                 ) -> dict[str, Any]:
    """The columns every row of ``case`` carries."""
    return {"sweep": sweep, "case_id": case.case_id, "scenario": case.scenario,
            "variant": case.variant, "path_id": case.path_id, "path_seed": case.path_seed,
            "waypoints": json.dumps(case.waypoints), "mode": case.mode,
            "iterations": case.iterations,
            "model_margin": case.transfer.model_margin if case.transfer else float("nan"),
            "learn_paths": len(case.learn_paths), "case": json.dumps(case.to_dict(),
                                                                     sort_keys=True),
            "spec": spec_json, "versions": versions_json}


def case_rows(case: Case, rows: list[dict[str, Any]] | None, error: str | None,
              sweep: str, spec_json: str, versions_json: str) -> list[dict[str, Any]]:
    """The table rows of a finished case: its iterations, or one row with ``error``."""
    cols = case_columns(case, sweep, spec_json, versions_json)
    if error is not None or not rows:
        return [{**cols, "iteration": -1, "status": "failed", "error": error or "no rows"}]
    return [{**cols, **r, "status": "ok", "error": ""} for r in rows]


def case_file(out: Path, case_id: str) -> Path:
    return Path(out) / CASES_DIR / f"{case_id}.parquet"


def write_case(out: Path, case_id: str, rows: list[dict[str, Any]]) -> Path:
    """Write the case's rows (atomically: a rerun never sees half a case)."""
    f = case_file(out, case_id)
    f.parent.mkdir(parents=True, exist_ok=True)
    tmp = f.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    tmp.replace(f)
    return f


def done_cases(out: Path, retry_failed: bool = False) -> set[str]:
    """Case ids with a case file (``retry_failed``: without the failed ones)."""
    d = Path(out) / CASES_DIR
    if not d.is_dir():
        return set()
    done = set()
    for f in d.glob("*.parquet"):
        if retry_failed and "failed" in pq.read_table(f, columns=["status"]).column(
                "status").to_pylist():
            continue
        done.add(f.stem)
    return done


def assemble(out: Path, order: list[str]) -> pa.Table:
    """``DIR/results.parquet`` of the case files of ``order`` (case ids), in that order."""
    tables = [pq.read_table(case_file(out, c)) for c in order if case_file(out, c).is_file()]
    if tables:
        table = pa.concat_tables(tables, promote_options="default")
    else:
        table = pa.table({"case_id": pa.array([], pa.string())})
    pq.write_table(table, Path(out) / RESULTS)
    return table


def append_placement(out: Path, records: list[dict[str, Any]]) -> None:
    """Add ``records`` to ``DIR/placement.parquet``."""
    if not records:
        return
    f = Path(out) / PLACEMENT
    new = pa.Table.from_pylist(records)
    if f.is_file():
        new = pa.concat_tables([pq.read_table(f), new], promote_options="default")
    pq.write_table(new, f)
