"""``ilc-scenario new``: a commented scenario file for any arm, written from its description.

    ilc-scenario new --robot URDF_OR_MJCF [--joints J ...] [--payload-mass KG] [--limits FILE]
                     [--waypoints N --seed S | --waypoints-file F] [--name NAME] --out FILE

What the file holds, all from the model:

- ``robot.joints``: the movable joints, grippers locked (a joint named like a gripper or
  finger, or a prismatic joint on an arm of revolute joints), at 0 or the nearest position in
  their range; fixed joints are not joints of the model;
- the limits the description gives (URDF ``<limit>``) plus ``--limits FILE`` (project or
  MoveIt format), the missing ones named in a comment;
- ``controller.*``: the gains designed from the model (``robot_path.gains``) for the path;
- ``plant.payload_*``: ``--payload-mass`` kg as a point mass on the tip of the controlled chain
  (``robot_path.description.chain_tip``), the body the hybrid learner identifies it on;
- ``path.waypoints``: ``--waypoints N`` random configurations (seed ``--seed``) within the
  middle of the position limits (collision-agnostic), or the rows of ``--waypoints-file``
  (whitespace/comma separated, one waypoint per line, rad);
- the sensing block of a real arm (a 500 Hz joint_state_broadcaster with stamp jitter, 1 %
  drops, 2 ms torque lag, calibrated torque scale/bias, encoder quantization) and the learner
  settings that go with it (hybrid mode).

The file is checked as ``ilc-experiment`` checks it (``preflight``) before it is written.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
from robot_path.description import (
    chain_tip,
    movable_joints,
    read_full_model,
)
from robot_path.input_errors import INPUT_ERRORS, report_input_error
from robot_path.params import ParamsError
from robot_path.robot_model import load_robot, resolve_description

#: Joint names that mark a gripper (locked by default).
GRIPPER_NAME = re.compile(r"grip|finger|jaw|claw|hand", re.IGNORECASE)
#: Random waypoints stay in this central fraction of each joint's position range.
PATH_FRACTION = 0.5
#: ... and at most this far from the range's centre, rad.
PATH_HALF_WIDTH = 1.2
#: Positions of joints without limits (continuous) are drawn around 0 within +-this, rad.
UNLIMITED_HALF_WIDTH = 1.0


def controlled_joints(description: str) -> tuple[tuple[str, ...], dict[str, float]]:
    """(controlled joints, {locked gripper joint: position}) of a description."""
    path, _ = resolve_description(description)
    model = read_full_model(path)
    movable = movable_joints(model)
    kinds = {model.names[j]: model.joints[j].shortname() for j in range(1, model.njoints)}
    revolute = [j for j in movable if "Prismatic" not in kinds[j]]
    locked = {}
    for j in movable:
        gripper = GRIPPER_NAME.search(j) or ("Prismatic" in kinds[j] and len(revolute) >= 3)
        if gripper:
            jm = model.joints[model.getJointId(j)]
            lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
            locked[j] = float(np.clip(0.0, lo, hi)) if lo <= hi else 0.0
    return tuple(j for j in movable if j not in locked), locked


def random_waypoints(lower: np.ndarray, upper: np.ndarray, count: int, seed: int) -> np.ndarray:
    """``(count, n)`` random configurations, rad, in the middle of the position limits."""
    if count < 2:
        raise ParamsError(f"--waypoints must be >= 2, got {count}")
    rng = np.random.default_rng(seed)
    finite = np.isfinite(lower) & np.isfinite(upper) & (upper - lower < 2 * np.pi)
    lo, hi = np.where(finite, lower, 0.0), np.where(finite, upper, 0.0)
    centre = 0.5 * (lo + hi)
    half = np.where(finite, np.minimum(0.5 * PATH_FRACTION * (hi - lo), PATH_HALF_WIDTH),
                    UNLIMITED_HALF_WIDTH)
    return np.round(centre + rng.uniform(-1.0, 1.0, (count, lower.size)) * half, 3)


def read_waypoints(path: Path, n: int) -> np.ndarray:
    """Waypoints of a text file: one per line, ``n`` values (rad), '#' comments."""
    rows = []
    for k, line in enumerate(Path(path).read_text().splitlines(), 1):
        line = line.split("#")[0].replace(",", " ").strip()
        if not line:
            continue
        try:
            row = [float(x) for x in line.split()]
        except ValueError:
            raise ParamsError(f"{path} line {k}: not numbers: {line!r}") from None
        if len(row) != n:
            raise ParamsError(f"{path} line {k}: {len(row)} values, the arm has {n} controlled "
                              "joints")
        rows.append(row)
    if len(rows) < 2:
        raise ParamsError(f"{path}: needs at least 2 waypoints, has {len(rows)}")
    return np.array(rows)


def _num(x: float) -> str:
    """A YAML float (ROS params need one type per list: ``1.0``, not ``1``; ``1.0e-05``)."""
    text = f"{float(x):.6g}"
    mantissa, e, exponent = text.partition("e")
    if "." not in mantissa and mantissa.lstrip("-").isdigit():
        mantissa += ".0"
    return mantissa + (e + exponent if e else "")


def _list(xs) -> str:
    return "[" + ", ".join(_num(x) for x in xs) + "]"


def scenario_text(args: argparse.Namespace) -> str:
    """The scenario file for the parsed ``args`` (see the module docstring)."""
    from ilc_experiment.scenario import load_scenario, preflight

    joints, locked = controlled_joints(args.robot)
    movable = movable_joints(read_full_model(resolve_description(args.robot)[0]))
    if args.joints:
        joints = tuple(args.joints)
        locked = {j: locked.get(j, 0.0) for j in movable if j not in joints}
    order = [j for j in movable if j in locked]
    robot = load_robot(args.robot, args.limits, joints=joints,
                       locked_positions=[locked[j] for j in order])
    lim = robot.limits
    if args.waypoints_file:
        wp = read_waypoints(args.waypoints_file, robot.dof)
    else:
        wp = random_waypoints(lim.lower, lim.upper, args.waypoints, args.seed)
    missing = [f"{key} of {[j for j, v in zip(robot.joint_names, getattr(lim, key)) if not np.isfinite(v)]}"  # noqa: E501
               for key in ("acceleration", "lower", "upper")
               if not np.isfinite(getattr(lim, key)).all()]
    tip = chain_tip(robot.model)
    n = robot.dof
    name = args.name or f"{robot.name}_payload"
    effort = lim.effort
    wp_lines = ",\n                 ".join(", ".join(f"{v:6.3f}" for v in row) for row in wp)
    lines = [
        f"# Scenario for '{robot.name}' ({args.robot}), written by `ilc-scenario new`: the",
        "# controlled joints, limits, gains, payload body and path come from the description.",
        f"# {n} controlled joints" + (f"; locked: {order} at {[locked[j] for j in order]}"
                                      if order else "") + ".",
        "# Limits: the description's <limit> values" + (f" and {args.limits}" if args.limits
                                                         else "") + "; "
        + ("missing: " + "; ".join(missing) + " (add them with --limits FILE)" if missing
           else "none missing") + ".",
        f"# Run: ilc-experiment --mode offline --scenario {args.out}",
        "/**:",
        "  ros__parameters:",
        "    scenario:",
        f"      name: {name}",
        "    robot:",
        f"      description: {args.robot}",
        f"      limits: \"{args.limits or ''}\"",
        f"      joints: \"{' '.join(robot.joint_names)}\"",
        f"      locked_positions: {_list([locked[j] for j in order] or [0.0])}"
        "   # rad or m, the locked joints in model order",
        "    path:",
        f"      # rad, {n} values per waypoint" + ("" if args.waypoints_file else
                                                   f" (random, seed {args.seed}, within the "
                                                   "middle of the position limits, "
                                                   "collision-agnostic)"),
        f"      waypoints: [{wp_lines}]",
        "    plant:                          # the true plant: what the model does not know",
        f"      payload_mass: {_num(args.payload_mass)}             # kg, a point mass",
        f"      payload_body: {tip}          # the tip of the controlled chain",
        "      payload_com: [0.0, 0.0, 0.0]  # m, in the payload body frame",
        "      payload_inertia: [0.0, 0.0, 0.0]",
        "    controller:",
        f"      rate_hz: {_num(args.rate_hz)}",
        f"      bandwidth_hz: {_num(args.bandwidth_hz)}   # the gains below are designed for it",
        f"      damping_ratio: {_num(args.damping_ratio)}",
        "      kp: GAINS_KP                   # N m/rad, from the model (robot_path.gains)",
        "      kd: GAINS_KD                   # N m s/rad",
        "    sim:",
        "      noise_q_std: 1.0e-5           # rad",
        "      noise_qd_std: 1.0e-3          # rad/s",
        f"      noise_tau_std: {_num(max(1e-4, 1e-3 * float(effort.min())))}"
        "          # N m, 0.1 % of the smallest torque limit",
        "      seed: 0",
        "      settle_time: 0.2",
        "      # what the joint_states report (a real joint_state_broadcaster)",
        "      joint_states_rate_hz: 500.0   # Hz, below the controller rate",
        "      stamp_jitter_std: 2.0e-5      # s",
        "      drop_rate: 0.01               # 1 % of the joint_states lost",
        "      torque_delay: 0.002           # s, measured effort lags the applied torque",
        f"      torque_scale_error: {_list([0.003 * (-1) ** k for k in range(n)])}"
        "  # calibrated",
        f"      torque_bias: {_list(np.round(1e-3 * effort, 4))}   # N m, 0.1 % of the limits",
        "      encoder_resolution: 2.0e-5    # rad",
        "    planner:",
        "      grid_intervals: 1000",
        "      effort_scale: 0.95            # 5 % torque headroom for the PD feedback",
        "    learner:",
        "      mode: hybrid                  # identified payload/friction/armature + alpha",
        f"      payload_body: {tip}",
        "      gamma1: 0.0",
        "      gamma2: 0.5",
        "      gamma3: 2.0",
        "      cutoff_hz: 40.0",
        "      grid_samples: 201",
        "      max_gap: 0.01                 # s: bridge lost joint_states up to 10 ms",
        "      period_tolerance: 0.25        # stamps within 1/4 period: jitter, snapped",
        "      torque_delay: 0.002           # s, known: compensated",
        "    experiment:",
        f"      iterations: {args.iterations}",
        "      start_tolerance: START_TOLERANCE  # rad: what the PD sags under a torque error of",
        "                                    # the 5 % headroom (at least 0.01)",
        "",
    ]
    text = "\n".join(lines)
    # the gains for this path: designed by the same code the experiment runs
    draft = Path(args.out).with_suffix(".draft.yaml")
    draft.parent.mkdir(parents=True, exist_ok=True)
    draft.write_text(text.replace("GAINS_KP", "[0.0]").replace("GAINS_KD", "[0.0]"))
    try:
        scenario = load_scenario(str(draft))
        preflight(scenario)
    finally:
        draft.unlink(missing_ok=True)
    g = scenario.gains
    text = text.replace("GAINS_KP", _list(g.kp)).replace("GAINS_KD", _list(g.kd))
    return text.replace("START_TOLERANCE", _num(start_tolerance(effort, np.asarray(g.kp))))


#: The start check's tolerance is at least this, rad.
MIN_START_TOLERANCE = 0.01


def start_tolerance(effort: np.ndarray, kp: np.ndarray, headroom: float = 0.05) -> float:
    """``experiment.start_tolerance`` for gains ``kp`` (N m/rad): the position error (rad) at
    which the PD balances a torque error of ``headroom`` times the effort limits (N m), the
    share the planner keeps free, rounded up to 1 mrad; at least :data:`MIN_START_TOLERANCE`.
    A light arm with soft gains holds its pose that far off under what its model lacks."""
    sag = float(np.max(headroom * np.asarray(effort, float) / np.maximum(kp, 1e-12)))
    return max(MIN_START_TOLERANCE, float(np.ceil(sag * 1000.0) / 1000.0))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="ilc-scenario", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    n = sub.add_parser("new", help="write a scenario file from a robot description")
    n.add_argument("--robot", required=True,
                   help="URDF/MJCF path, package:// URI or shipped robot name")
    n.add_argument("--joints", nargs="+", default=None,
                   help="controlled joints (default: every movable joint but grippers)")
    n.add_argument("--payload-mass", type=float, default=1.0, metavar="KG",
                   help="payload on the tip of the chain, kg (default 1)")
    n.add_argument("--limits", default=None, metavar="FILE",
                   help="limits file adding to the description's (project or MoveIt format)")
    n.add_argument("--waypoints", type=int, default=3, metavar="N",
                   help="random waypoints (default 3)")
    n.add_argument("--seed", type=int, default=0, help="seed of the random waypoints")
    n.add_argument("--waypoints-file", type=Path, default=None, metavar="F",
                   help="waypoints, one per line (rad), instead of random ones")
    n.add_argument("--rate-hz", type=float, default=1000.0, help="controller rate, Hz")
    n.add_argument("--bandwidth-hz", type=float, default=None,
                   help="closed-loop bandwidth of the gains, Hz (default: robot_path.gains')")
    n.add_argument("--damping-ratio", type=float, default=None,
                   help="damping ratio of the gains (default: robot_path.gains')")
    n.add_argument("--iterations", type=int, default=4, help="experiment.iterations")
    n.add_argument("--name", default=None, help="scenario.name (default: <robot>_payload)")
    n.add_argument("--out", required=True, type=Path, help="scenario file to write")
    args = p.parse_args(argv)
    from robot_path.gains import GAIN_PARAMS

    defaults = {s.name: s.default for s in GAIN_PARAMS}
    if args.bandwidth_hz is None:
        args.bandwidth_hz = defaults["controller.bandwidth_hz"]
    if args.damping_ratio is None:
        args.damping_ratio = defaults["controller.damping_ratio"]
    if not args.payload_mass >= 0:
        p.error(f"--payload-mass must be >= 0 kg, got {args.payload_mass}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        text = scenario_text(args)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    except INPUT_ERRORS as e:
        return report_input_error("ilc-scenario", e)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
