"""Benchmark: torque-rate-limited plans (planner.torque_rate_limit) against the bang-bang plan.

Cases: the default scenario (ur5e_payload: path, grid settings and PD gains; planned with its true
plant's model, see :func:`default_case`) and the 7-DOF panda with a 3 kg payload of
``benchmarks/planner.py``. For a sweep of limits (off, then fractions of the bang-bang plan's
largest feed-forward rate, loose to tight) and N = 500 and 1000: duration and its increase over the
unlimited plan at the same N; solve time (median of ``--runs``; reachability + SCP, coefficients
excluded; wall and this process' CPU time) and SCP iterations; in the same run the solve time of
the all-rows LP solver (``benchmarks/rate_all_rows.py``; one run) and its duration against the
planner's row generation; the rate ratio (max |d tau_ff / dt| / limit) of the 1 kHz reference and
of a 10 kHz resampling; and, at N = 1000, the RMS tracking error on the MuJoCo plant with the same
PD gains. The plant is the planning model itself (no noise; the panda with kp = 400, kd = 40, the
defaults) so that the error measures how well the motion can be tracked, not how wrong the model
is.

Reference: the default scenario at the limit that halves the largest step, solved with IPOPT on
the same discretization with a 4x finer grid, rate constraints exact (``|D| sqrt(b) <= L``),
warm-started from the SCP solution at that grid; the table gives the N = 1000 plan's duration
error against it.

Usage: ``python benchmarks/torque_rate.py --json PATH [--plot PNG] [--runs 3] [--no-ipopt]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
from ilc_experiment.scenario import load_scenario
from robot_path.reference import JointReference
from robot_path.robot_model import load_robot
from robot_path.run_metrics import run_metrics
from robot_path.smooth_time_law import SmoothTimeLaw
from robot_sim.sim_params import mismatch_from_params, plant_from_params, settle_time
from robot_sim.true_plant import true_plant_model
from topt_planner.planner import PlannerSettings, TimeOptimalPlanner
from topt_planner.planner_params import planner_settings_from_params
from topt_planner.torque_rate import RateSCP
from topt_planner.verification import torque_rate_ratio

sys.path.insert(0, str(Path(__file__).resolve().parent))
from planner import CASES, load_case  # the panda case of the planner benchmark
from rate_all_rows import AllRowsPlanner

GRIDS = (500, 1000)
FRACTIONS = (1.0, 0.5, 0.25, 0.1)  # of the bang-bang plan's largest rate (loose to tight)


def default_case():
    """Default scenario: planning model = its true plant (payload, armature, viscous damping, link
    mass errors; the oracle's model). Left out of the plant: noise, Coulomb friction
    (frictionloss: its sign step at a velocity reversal is not rate-limited) and the two
    mismatches the planning model does not hold (Stribeck friction, torque ripple), so that the
    tracking error measures smoothness, not model error (with them the RMS error is 5x larger
    and the same for every limit). (The nominal model on a plant without armature is no option:
    with these gains the wrists are unstable at 1 kHz without it.)"""
    sc = load_scenario(None)
    p = dict(sc.params)
    for key in ("sim.noise_q_std", "sim.noise_qd_std", "sim.noise_tau_std"):
        p[key] = 0.0
    p["plant.frictionloss"] = [0.0]
    p["plant.stribeck_static"] = [0.0]
    p["plant.ripple_amplitude"] = [0.0]
    model = true_plant_model(str(sc.robot.description), p.get("robot.limits") or None,
                             mismatch_from_params(p, sc.robot.dof))
    return "ur5e_payload", model, sc.path, planner_settings_from_params(sc.params), p, sc.robot


def panda_case():
    robot, path, case = load_case("panda")
    p = {"robot.description": "panda", "plant.payload_mass": case.payload_kg,
         "plant.payload_com": list(case.payload_pos),
         "plant.payload_inertia": list(case.payload_inertia), "plant.payload_body": "tool0",
         "path.waypoints": [float(x) for w in case.waypoints for x in w]}
    return "panda+3kg", robot, path, PlannerSettings(), p, load_robot("panda")


def tracking_rms(robot, params, trajectory) -> float:
    """RMS tracking error (rad) of the reference on the MuJoCo plant of ``params`` (``robot``:
    the nominal model the plant is built from)."""
    ref = JointReference.from_samples(robot.joint_names, trajectory)
    plant = plant_from_params(params, robot)
    plant.reseed(0)
    run = plant.run(ref, settle_time(params))
    return run_metrics(run, ref, robot.limits.effort)["rms_tracking_error_rad"]


def plan(robot, path, settings, runs: int, cpu: list | None = None,
         planner_type: type[TimeOptimalPlanner] = TimeOptimalPlanner):
    """(planner, result, median solve s) of ``runs`` plans (coefficients excluded); the median
    CPU time of this process (s, less sensitive to other processes' load) is appended to
    ``cpu``."""
    planner = planner_type(robot, path, settings)
    times, cpus, res = [], [], None
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        res = planner.plan(sample=False)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    if not res.ok:
        raise SystemExit(f"{robot.name} N={settings.grid_intervals}: {res.message}")
    if cpu is not None:
        cpu.append(statistics.median(cpus))
    return planner, res, statistics.median(times)


def sweep(case, runs: int) -> tuple[list[dict], float]:
    name, robot, path, base, params, nominal = case
    records = []
    free_duration = {}
    # the limits are fractions of the largest feed-forward rate of the N = 1000 bang-bang plan
    planner, res, _ = plan(robot, path, replace(base, grid_intervals=1000), 1)
    step_rate = torque_rate_ratio(planner.sample(res.law, None), np.ones(robot.dof),
                                  robot.joint_names).ratio
    for n in GRIDS:
        settings = replace(base, grid_intervals=n, torque_rate_limit=())
        planner, res, t_solve = plan(robot, path, settings, runs)
        traj = planner.sample(res.law, None)
        free_duration[n] = res.duration
        rms = tracking_rms(nominal, params, traj) if n == 1000 else float("nan")
        records.append({"case": name, "N": n, "limit_Nm_per_s": 0.0, "fraction": 0.0,
                        "duration_s": res.duration, "increase_pct": 0.0, "solve_s": t_solve,
                        "solve_cpu_s": float("nan"), "full_lp_solve_cpu_s": float("nan"),
                        "scp_iterations": res.scp_iterations, "lp_count": 0, "lp_rows_max": 0,
                        "rows": 0, "full_lp_solve_s": float("nan"),
                        "full_lp_duration_rel": float("nan"), "rate_ratio_1khz": float("nan"),
                        "rate_ratio_10khz": float("nan"), "rms_tracking_error_rad": rms,
                        "max_step_Nm": torque_rate_ratio(traj, np.ones(robot.dof),
                                                         robot.joint_names).max_step})
        for frac in FRACTIONS:
            limit = frac * step_rate
            settings = replace(base, grid_intervals=n, torque_rate_limit=(limit,))
            cpu: list[float] = []
            planner, res, t_solve = plan(robot, path, settings, runs, cpu)
            _, old, t_old = plan(robot, path, settings, 1, cpu, AllRowsPlanner)
            traj = planner.sample(res.law, None)
            lim = planner.rate_limit
            khz = torque_rate_ratio(traj, lim, robot.joint_names)
            fine = torque_rate_ratio(planner.sample(res.law, None, 1e-4), lim, robot.joint_names)
            rms = tracking_rms(nominal, params, traj) if n == 1000 else float("nan")
            records.append({
                "case": name, "N": n, "limit_Nm_per_s": limit, "fraction": frac,
                "duration_s": res.duration,
                "increase_pct": 100.0 * (res.duration / free_duration[n] - 1.0),
                "solve_s": t_solve, "solve_cpu_s": cpu[0], "full_lp_solve_cpu_s": cpu[1],
                "scp_iterations": res.scp_iterations,
                "lp_count": len(res.extras["rate_info"]["lp_rows"]),
                "lp_rows_max": max(res.extras["rate_info"]["lp_rows"]),
                "rows": res.extras["rate_info"]["rows"],
                "full_lp_solve_s": t_old, "full_lp_duration_rel": old.duration / res.duration - 1,
                "rate_ratio_1khz": khz.ratio, "rate_ratio_10khz": fine.ratio,
                "rms_tracking_error_rad": rms, "max_step_Nm": khz.max_step})
            print(f"  {name} N={n} limit={limit:.0f}: {res.duration:.5f} s, "
                  f"{t_solve:.3f} s solve, {cpu[0]:.3f} s CPU ({t_old:.3f} s, {cpu[1]:.3f} s CPU "
                  f"all rows), {res.scp_iterations} it", flush=True)
    return records, step_rate


def ipopt_reference(robot, path, settings, start: SmoothTimeLaw | None = None) -> dict:
    """The rate-limited problem on ``settings``' grid solved by IPOPT with exact rate rows."""
    planner = TimeOptimalPlanner(robot, path, settings)
    t0 = time.perf_counter()
    scp_res = planner.plan(sample=False)
    if not scp_res.ok:
        raise SystemExit(f"IPOPT reference: SCP start failed: {scp_res.message}")
    t_scp = time.perf_counter() - t0
    b0, a0 = scp_res.law.b, scp_res.law.a
    scp = RateSCP(planner.rate_problem(None))
    N = scp.N
    k, coef, lo, hi, what = scp.rows(b0)
    keep = ~what.is_("torque rate limit")
    nv = 2 * (N - 1)
    ri, ci, vi = scp._assemble(k[keep], coef[keep])
    G = ca.DM.triplet(ri.tolist(), ci.tolist(), vi.tolist(), int(keep.sum()), nv)
    x = ca.MX.sym("x", nv)
    b = ca.vertcat(0, x[0::2], 0)
    # exact rate rows: D sqrt(b) in [-L, L] (D affine in the local variables)
    tau = scp._torque(b0)
    limited = np.flatnonzero(np.isfinite(scp.p.rate))
    rows_d, cols_d, vals_d, const_d, bnode, lim = [], [], [], [], [], []
    r0 = 0
    for c, const, bvar in scp._rate_terms(tau):
        for j in limited:
            kk = np.arange(N)
            rr, cc, vv = scp._assemble(kk, c[:, j, :])
            rows_d.append(rr + r0)
            cols_d.append(cc)
            vals_d.append(vv)
            const_d.append(const[:, j])
            bnode.append(kk + bvar // 2)
            lim.append(np.full(N, scp.p.rate[j]))
            r0 += N
    Dm = ca.DM.triplet(np.concatenate(rows_d).tolist(), np.concatenate(cols_d).tolist(),
                       np.concatenate(vals_d).tolist(), r0, nv)
    bn = np.concatenate(bnode)
    sq = ca.sqrt(b + 1e-12)
    rate = (ca.mtimes(Dm, x) + ca.DM(np.concatenate(const_d))) * sq[bn.tolist()]
    ds = scp.ds
    J = 3 * ds[0] / sq[1] + 3 * ds[-1] / sq[N - 1] + ca.sum1(
        ca.DM(2 * ds[1:-1]) / (sq[1:N - 1] + sq[2:N]))
    g = ca.vertcat(ca.mtimes(G, x), rate / ca.DM(np.concatenate(lim)))
    lbg = np.concatenate([lo[keep], -np.ones(r0)])
    ubg = np.concatenate([hi[keep], np.ones(r0)])
    bi = 2 * np.arange(N - 1)
    lbx = np.full(nv, -np.inf)
    ubx = np.full(nv, np.inf)
    lbx[bi], ubx[bi] = 0.0, scp.p.b_max[1:N]
    x0 = np.zeros(nv)
    x0[bi], x0[bi + 1] = b0[1:N], a0[1:N]
    solver = ca.nlpsol("ref", "ipopt", {"x": x, "f": J, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-10,
                        "ipopt.max_iter": 3000, "ipopt.warm_start_init_point": "yes"})
    t1 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    t_ipopt = time.perf_counter() - t1
    w = np.array(sol["x"]).ravel()
    bb = np.r_[0.0, np.maximum(w[0::2], 0.0), 0.0]
    aa = np.r_[0.0, w[1::2], 0.0]
    law = SmoothTimeLaw.from_nodes(scp.s, bb, aa)
    return {"N": settings.grid_intervals, "status": solver.stats()["return_status"],
            "duration_s": law.duration, "scp_duration_s": scp_res.duration,
            "scp_s": t_scp, "ipopt_s": t_ipopt,
            "ipopt_iterations": solver.stats()["iter_count"]}


def print_table(records: list[dict], runs: int) -> None:
    print(f"torque-rate-limited plans: solve = median of {runs} (reachability + SCP, no "
          f"coefficients); all rows = the all-rows solver, 1 run; LPs = LPs solved (row "
          f"generation rounds included); rate ratio = max |dtau/dt| / limit; RMS on the "
          f"exact-model plant")
    head = (f"{'case':<14}{'N':>6}{'limit Nm/s':>12}{'T s':>10}{'+T %':>8}{'solve s':>9}"
            f"{'CPU s':>7}{'all rows s':>11}{'CPU s':>7}{'SCP it':>7}{'LPs':>5}{'rate 1kHz':>11}"
            f"{'rate 10kHz':>11}{'max step Nm':>12}{'RMS e rad':>11}")
    print(head)
    print("-" * len(head))
    for r in records:
        print(f"{r['case']:<14}{r['N']:>6}{r['limit_Nm_per_s']:>12.0f}{r['duration_s']:>10.5f}"
              f"{r['increase_pct']:>8.3f}{r['solve_s']:>9.3f}{r['solve_cpu_s']:>7.3f}"
              f"{r['full_lp_solve_s']:>11.3f}{r['full_lp_solve_cpu_s']:>7.3f}"
              f"{r['scp_iterations']:>7}{r['lp_count']:>5}"
              f"{r['rate_ratio_1khz']:>11.6f}{r['rate_ratio_10khz']:>11.6f}"
              f"{r['max_step_Nm']:>12.3f}{r['rms_tracking_error_rad']:>11.3e}")


def plot(records: list[dict], path: Path) -> None:
    """Duration against the limit per case and N (the unlimited plan as a dashed line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = sorted({r["case"] for r in records})
    fig, axes = plt.subplots(1, len(cases), figsize=(5 * len(cases), 4), squeeze=False)
    for ax, case in zip(axes[0], cases):
        for i, n in enumerate(GRIDS):
            rs = sorted((r for r in records if r["case"] == case and r["N"] == n
                         and r["limit_Nm_per_s"] > 0), key=lambda r: r["limit_Nm_per_s"])
            free = next(r for r in records if r["case"] == case and r["N"] == n
                        and r["limit_Nm_per_s"] == 0)
            ax.semilogx([r["limit_Nm_per_s"] for r in rs], [r["duration_s"] for r in rs],
                        f"C{i}o-", label=f"N = {n}")
            ax.axhline(free["duration_s"], color=f"C{i}", ls="--", lw=0.8,
                       label=f"N = {n}, no limit")
        ax.set_title(case)
        ax.set_xlabel("torque-rate limit [N m/s]")
        ax.set_ylabel("duration [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, required=True, help="write the records here")
    parser.add_argument("--plot", type=Path, help="duration vs limit PNG (default: beside JSON)")
    parser.add_argument("--runs", type=int, default=3, help="runs per median")
    parser.add_argument("--no-ipopt", action="store_true", help="skip the IPOPT reference")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    assert "panda" in CASES
    load = {"start": os.getloadavg()}
    records = []
    steps = {}
    for case in (default_case(), panda_case()):
        recs, steps[case[0]] = sweep(case, args.runs)
        records += recs
    load["after_sweep"] = os.getloadavg()
    print_table(records, args.runs)
    print(f"load average (1, 5, 15 min): start {load['start']}, after the sweep "
          f"{load['after_sweep']}")
    out = {"records": records, "largest_rate_Nm_per_s": steps, "load_average": load}
    if not args.no_ipopt:
        name, robot, path, base, _, _ = default_case()
        limit = 0.5 * steps[name]
        ref = ipopt_reference(robot, path, replace(base, grid_intervals=4 * 1000,
                                                   torque_rate_limit=(limit,)))
        ours = next(r for r in records if r["case"] == name and r["N"] == 1000
                    and r["fraction"] == 0.5)
        ref["limit_Nm_per_s"] = limit
        ref["n1000_duration_s"] = ours["duration_s"]
        ref["n1000_error_pct"] = 100.0 * (ours["duration_s"] / ref["duration_s"] - 1.0)
        out["ipopt_reference"] = ref
        print(f"IPOPT reference ({name}, limit {limit:.0f} N m/s, N = {ref['N']}): "
              f"{ref['duration_s']:.6f} s ({ref['status']}, {ref['ipopt_iterations']} it, "
              f"{ref['ipopt_s']:.1f} s; SCP at that N {ref['scp_duration_s']:.6f} s); "
              f"N = 1000 plan {ours['duration_s']:.6f} s: {ref['n1000_error_pct']:+.4f} %")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    out["records"] = [{k: None if isinstance(v, float) and np.isnan(v) else v
                       for k, v in r.items()} for r in records]  # strict JSON: no NaN
    args.json.write_text(json.dumps(out, indent=2, allow_nan=False) + "\n")
    print(f"wrote {args.json}")
    png = args.plot or args.json.with_suffix(".png")
    plot(records, png)
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
