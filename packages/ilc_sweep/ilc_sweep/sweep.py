"""``ilc-sweep SPEC.yaml --out DIR [--address ADDR]``: a study, every case a Ray task.

    ilc-sweep SPEC.yaml --out DIR [--address auto|HOST:PORT|ray://HOST:PORT] [--cpus N]
              [--node-ip-address IP] [--retry-failed] [--max-retries N]

Expands the spec (``ilc_sweep.spec``) into cases, skips those ``DIR`` holds already (a rerun
goes on where a stopped sweep ended), runs the others as Ray tasks of one CPU each
(``ilc_sweep.cases.run_case``) and writes ``DIR/results.parquet``, ``DIR/placement.parquet``
(``ilc_sweep.table``) and ``DIR/sweep.html`` (``ilc_sweep.report``, rewritten as cases finish).
A case that raises is recorded with its error; one whose node died is run again by Ray
(``--max-retries``) and recorded once.

Without ``--address`` the command starts a local single-node Ray instance (``--cpus``, default
all) and stops it at the end: every Ray process it starts binds to 127.0.0.1 only
(``_node_ip_address``, and Ray's single-node setting ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``
without which its servers listen on every interface and it asks an outside route for its own
address), with no dashboard and ``RAY_USAGE_STATS_ENABLED=0``: nothing leaves the machine.
``--node-ip-address`` is the driver's address on a real cluster. Exit 0 when every case succeeded,
1 when some failed, 2 for a bad spec or option.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
from robot_path.input_errors import INPUT_ERRORS, report_input_error

from ilc_sweep.report import Progress, write_html
from ilc_sweep.spec import Case, expand, load_spec
from ilc_sweep.table import (
    append_placement,
    assemble,
    case_rows,
    done_cases,
    versions,
    write_case,
)

LOOPBACK = "127.0.0.1"
#: Resource names every Ray node has (the rest are a node's custom resources).
_STANDARD = {"CPU", "GPU", "memory", "object_store_memory"}


def case_task(case: dict[str, Any], cache_dir: str) -> dict[str, Any]:
    """Run one case where Ray placed it: its rows or its error, and where it ran."""
    import ray

    from ilc_sweep.cases import run_case

    t0 = time.monotonic()
    out: dict[str, Any] = {"node_id": ray.get_runtime_context().get_node_id(),
                           "pid": os.getpid()}
    try:
        out["rows"], out["error"] = run_case(Case.from_dict(case), Path(cache_dir)), None
    except Exception as e:  # a failed case is recorded, never stops the sweep
        last = traceback.format_exception_only(type(e), e)[-1].strip()
        out["rows"], out["error"] = None, last
    out["wall_s"] = time.monotonic() - t0
    return out


def connect(address: str | None, cpus: int | None, node_ip: str = LOOPBACK) -> Path | None:
    """``ray.init`` on loopback: a local instance (``address`` None; returns its temp dir, to
    remove after ``ray.shutdown``) or an existing cluster."""
    import ray

    if address not in (None, "auto"):
        reachable(address.removeprefix("ray://"))
    if address is None:
        tmp = tempfile.mkdtemp(prefix="ilc_ray_")  # short: Ray's socket paths must fit
        ray.init(num_cpus=cpus, include_dashboard=False, _node_ip_address=node_ip,
                 _temp_dir=tmp, log_to_driver=False, configure_logging=False)
        return Path(tmp)
    if address.startswith("ray://"):
        ray.init(address=address, log_to_driver=False, configure_logging=False)
    else:
        ray.init(address=address, _node_ip_address=node_ip, log_to_driver=False,
                 configure_logging=False)
    return None


def reachable(host_port: str, timeout: float = 10.0) -> None:
    """Raise ConnectionError unless ``HOST:PORT`` accepts a TCP connection (``ray.init``
    retries an unreachable cluster for minutes)."""
    host, sep, port = host_port.rpartition(":")
    if not sep or not port.isdigit():
        raise ConnectionError(f"address must be HOST:PORT, got '{host_port}'")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as e:
        raise ConnectionError(f"nothing answers at {host_port} ({e.strerror or e})") from None


def node_labels() -> dict[str, str]:
    """Node id -> its custom resource names (comma separated; '' for none)."""
    import ray

    out = {}
    for n in ray.nodes():
        names = sorted(k for k in n.get("Resources", {}) if k not in _STANDARD
                       and not k.startswith("node:") and not k.startswith("accelerator"))
        out[n["NodeID"]] = ",".join(names)
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="ilc-sweep", description=__doc__.split("\n")[0])
    p.add_argument("spec", type=Path, help="sweep spec (YAML)")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--address", default=None,
                   help="existing Ray cluster: auto, HOST:PORT (GCS) or ray://HOST:PORT "
                        "(default: start a local instance)")
    p.add_argument("--node-ip-address", default=LOOPBACK, metavar="IP",
                   help="address this machine's Ray processes bind to (default 127.0.0.1: "
                        "nothing leaves the machine)")
    p.add_argument("--cpus", type=int, default=None,
                   help="CPUs of the local instance (default: all)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run the cases recorded as failed again")
    p.add_argument("--max-retries", type=int, default=3,
                   help="times Ray runs a case again whose worker or node died")
    p.add_argument("--progress-s", type=float, default=5.0, metavar="S",
                   help="seconds between progress lines")
    args = p.parse_args(argv)
    if args.cpus is not None and args.cpus < 1:
        p.error(f"--cpus must be >= 1, got {args.cpus}")
    if args.max_retries < 0:
        p.error(f"--max-retries must be >= 0, got {args.max_retries}")
    return args


class RayConnectError(RuntimeError):
    """Ray could not be started or reached."""


def unique(cases: list[Case]) -> list[Case]:
    """``cases`` without repeats of the same case id (first kept)."""
    seen: dict[str, Case] = {}
    for c in cases:
        seen.setdefault(c.case_id, c)
    return list(seen.values())


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        spec = load_spec(args.spec)
        cases = unique(expand(spec))
        out: Path = args.out
        out.mkdir(parents=True, exist_ok=True)
    except INPUT_ERRORS as e:
        return report_input_error("ilc-sweep", e)
    spec_text = args.spec.read_text()
    spec_json = json.dumps(spec.raw, sort_keys=True, default=str)
    versions_json = json.dumps(versions(), sort_keys=True)
    order = [c.case_id for c in cases]
    done = done_cases(out, retry_failed=args.retry_failed)
    todo = [c for c in cases if c.case_id not in done]
    print(f"sweep '{spec.name}': {len(cases)} case(s), {len(cases) - len(todo)} done already, "
          f"{len(todo)} to run, output {out}", flush=True)
    n_ok = n_failed = 0
    if todo:
        try:
            n_ok, n_failed = run_cases(args, spec.name, todo, len(cases) - len(todo),
                                       len(cases), out, spec_text, spec_json, versions_json,
                                       order)
        except RayConnectError as e:
            print(f"ilc-sweep: {e}", file=sys.stderr, flush=True)
            return 2
    table = assemble(out, order)
    rows = table.to_pylist()
    failed = sum(1 for r in rows if r.get("status") == "failed")
    ok_cases = len({r["case_id"] for r in rows if r.get("status") == "ok"})
    write_html(out, spec.name, rows, Progress(len(cases), ok_cases, failed, 0, 0.0, True),
               spec_text)
    print(f"finished: {ok_cases} case(s) ok, {failed} failed ({n_ok} ok and {n_failed} failed "
          f"in this run); wrote {out / 'results.parquet'}, {out / 'sweep.html'}", flush=True)
    return 1 if failed else 0


def run_cases(args: argparse.Namespace, name: str, todo: list[Case], already: int, total: int,
              out: Path, spec_text: str, spec_json: str, versions_json: str,
              order: list[str]) -> tuple[int, int]:
    """Submit ``todo`` and record each case as it finishes; returns (ok, failed)."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    if args.address is None:
        # A single-node instance: Ray then binds every server to the node address (loopback)
        # instead of all interfaces, and asks no outside route for its own address. Read when
        # ray is imported.
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray

    try:
        tmp = connect(args.address, args.cpus, args.node_ip_address)
    except Exception as e:  # Ray's errors for an unreachable cluster vary: one line, exit 2
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise RayConnectError(f"cannot start or reach Ray at {args.address or 'a local instance'}"
                            f": {first}") from None
    try:
        task = ray.remote(num_cpus=1, max_retries=args.max_retries)(case_task)
        cache = str(out / "models")
        pending = {task.remote(c.to_dict(), cache): c for c in todo}
        labels: dict[str, str] = {}
        ok = failed = 0
        t0 = last_line = time.monotonic()
        base_done = already
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=args.progress_s)
            placements = []
            for ref in ready:
                case = pending.pop(ref)
                try:
                    res = ray.get(ref)
                except Exception as e:  # task lost beyond its retries
                    res = {"rows": None, "error": f"{type(e).__name__}: {str(e).splitlines()[0]}",
                           "node_id": "", "pid": -1, "wall_s": float("nan")}
                rows = case_rows(case, res["rows"], res["error"], name, spec_json,
                                 versions_json)
                write_case(out, case.case_id, rows)
                if res["node_id"] and res["node_id"] not in labels:
                    labels = node_labels()
                placements.append({"case_id": case.case_id, "node_id": res["node_id"],
                                   "node": labels.get(res["node_id"], ""), "pid": res["pid"],
                                   "wall_s": res["wall_s"], "status": rows[0]["status"]})
                if res["error"] is None:
                    ok += 1
                else:
                    failed += 1
                    print(f"case {case.case_id} ({case.scenario} {case.path_id} {case.mode}) "
                          f"failed: {res['error']}", flush=True)
            append_placement(out, placements)
            now = time.monotonic()
            if ready or now - last_line >= args.progress_s:
                finished = ok + failed
                cpus = int(ray.cluster_resources().get("CPU", 1))
                running = min(len(pending), max(cpus, 1))
                eta = ((now - t0) / finished * len(pending)) if finished else None
                prog = Progress(total, base_done + ok, failed, running, eta, not pending)
                if now - last_line >= args.progress_s or not pending:
                    print(prog.line(), flush=True)
                    rows_now = [r for f in (out / "cases").glob("*.parquet")
                                for r in pq.read_table(f).to_pylist()]
                    write_html(out, name, rows_now, prog, spec_text)
                    last_line = now
        return ok, failed
    finally:
        ray.shutdown()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
